//! What FMI 2 and FMI 3 share at the C boundary: every entry runs inside
//! `catch_unwind` (a panic never crosses into the master) and gives the master back
//! its floating-point mode (MXCSR) on every return, NULL instances and NULL
//! arrays are refused, and FMU states are boxed snapshots whose addresses the
//! instance remembers, so a stale or foreign state pointer is refused rather than
//! dereferenced.

use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::instance::{Failure, Instance, Outcome, Status};
use crate::model::Model;
use crate::variables::{Type, Value};

pub const OK: i32 = Status::Ok as i32;
pub const ERROR: i32 = Status::Error as i32;

/// Runs `f` on the instance behind `c`; failures are logged and turned into a status.
pub fn with_instance<M: Model>(c: *mut c_void, what: &str, f: impl FnOnce(&mut Instance<M>) -> Outcome<()>) -> i32 {
    if c.is_null() {
        return ERROR;
    }
    let raw = c as *mut Instance<M>;
    let _mode = qlmpvic_control::linalg::standard();
    // SAFETY: a non-NULL instance pointer is one this library handed out (the FMI contract).
    match catch_unwind(AssertUnwindSafe(|| f(unsafe { &mut *raw }))) {
        Ok(Ok(())) => OK,
        Ok(Err(fail)) => unsafe { &*raw }.report(&fail) as i32,
        Err(_) => {
            let inst = unsafe { &mut *raw };
            inst.fail();
            inst.report(&Failure { status: Status::Error, message: format!("internal error in {what}; the instance is now in the Error state") }) as i32
        }
    }
}

/// A call that no co-simulation FMU of this kind supports: an error with a message.
pub fn unsupported<M: Model>(c: *mut c_void, what: &str) -> i32 {
    with_instance::<M>(c, what, |_| Err(Failure { status: Status::Error, message: format!("{what} is not supported by this FMU") }))
}

/// Runs `f` without an instance (instantiation), never unwinding into C.
pub fn guarded<T>(fallback: T, f: impl FnOnce() -> T) -> T {
    let _mode = qlmpvic_control::linalg::standard();
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(fallback)
}

// The three readers below are the FMI boundary: the exported C functions hand them the
// master's pointers, which the FMI contract makes valid for the given length (or NUL-
// terminated); they are safe to call from those functions and from nowhere else, so the
// lint that asks for `unsafe fn` is allowed here rather than at every exported function.

/// `n` elements at `p`; NULL is accepted only for n = 0.
#[allow(clippy::not_unsafe_ptr_arg_deref)]
pub fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Outcome<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Failure { status: Status::Error, message: format!("{what} is NULL for {n} values") });
    }
    // SAFETY: the master passes arrays of at least n elements (the FMI contract).
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

#[allow(clippy::not_unsafe_ptr_arg_deref)]
pub fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Outcome<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Failure { status: Status::Error, message: format!("{what} is NULL for {n} values") });
    }
    // SAFETY: as in `slice`.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

#[allow(clippy::not_unsafe_ptr_arg_deref)]
pub fn c_str(p: *const c_char) -> Option<String> {
    if p.is_null() {
        return None;
    }
    // SAFETY: FMI strings are NUL-terminated.
    Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

/// Gets values of type `ty` for `vrs` into `out` through `conv`.
pub fn get_values<M: Model, T>(inst: &mut Instance<M>, vrs: &[u32], out: &mut [T], ty: Type, conv: impl Fn(&Value) -> T) -> Outcome<()> {
    if out.len() != vrs.len() {
        return Err(Failure { status: Status::Error, message: format!("{} values for {} references", out.len(), vrs.len()) });
    }
    for (o, vr) in out.iter_mut().zip(vrs) {
        *o = conv(&inst.get(*vr, ty)?);
    }
    Ok(())
}

/// Sets values for `vrs` from `vals` through `conv`; all or none.
pub fn set_values<M: Model, T>(inst: &mut Instance<M>, vrs: &[u32], vals: &[T], conv: impl Fn(&T) -> Value) -> Outcome<()> {
    if vals.len() != vrs.len() {
        return Err(Failure { status: Status::Error, message: format!("{} values for {} references", vals.len(), vrs.len()) });
    }
    inst.set_many(vrs.iter().zip(vals).map(|(vr, v)| (*vr, conv(v))).collect())
}

/// A boxed snapshot handed to the master as an FMU state.
pub struct Snapshot(pub Vec<u8>);

fn known<M: Model>(inst: &Instance<M>, s: *mut c_void) -> Outcome<()> {
    if s.is_null() || !inst.states.contains(&(s as usize)) {
        return Err(Failure { status: Status::Error, message: "unknown FMU state (not from this instance, or freed)".into() });
    }
    Ok(())
}

/// get FMU state: a new snapshot, or an update of `*state` when it already is one.
pub fn get_state<M: Model>(inst: &mut Instance<M>, state: *mut *mut c_void) -> Outcome<()> {
    let slot = slice_mut(state, 1, "FMU state pointer")?;
    let bytes = inst.save_state()?;
    if !slot[0].is_null() && inst.states.contains(&(slot[0] as usize)) {
        // SAFETY: registered addresses are live boxed snapshots.
        unsafe { (*(slot[0] as *mut Snapshot)).0 = bytes };
    } else {
        slot[0] = register(inst, bytes);
    }
    Ok(())
}

pub fn register<M: Model>(inst: &mut Instance<M>, bytes: Vec<u8>) -> *mut c_void {
    let p = Box::into_raw(Box::new(Snapshot(bytes))) as *mut c_void;
    inst.states.insert(p as usize);
    p
}

pub fn snapshot<'a, M: Model>(inst: &Instance<M>, s: *mut c_void) -> Outcome<&'a Snapshot> {
    known(inst, s)?;
    // SAFETY: checked to be a live registered snapshot.
    Ok(unsafe { &*(s as *const Snapshot) })
}

pub fn set_state<M: Model>(inst: &mut Instance<M>, s: *mut c_void) -> Outcome<()> {
    let bytes = snapshot(inst, s)?.0.clone();
    inst.restore_state(&bytes)
}

pub fn free_state<M: Model>(inst: &mut Instance<M>, state: *mut *mut c_void) -> Outcome<()> {
    let slot = slice_mut(state, 1, "FMU state pointer")?;
    if slot[0].is_null() {
        return Ok(()); // freeing NULL is a no-op, as the standard says
    }
    known(inst, slot[0])?;
    inst.states.remove(&(slot[0] as usize));
    // SAFETY: registered, so boxed by `register` and not freed yet.
    drop(unsafe { Box::from_raw(slot[0] as *mut Snapshot) });
    slot[0] = std::ptr::null_mut();
    Ok(())
}

pub fn serialized_size<M: Model>(inst: &Instance<M>, s: *mut c_void, size: *mut usize) -> Outcome<()> {
    let n = snapshot(inst, s)?.0.len();
    slice_mut(size, 1, "size pointer")?[0] = n;
    Ok(())
}

pub fn serialize<M: Model>(inst: &Instance<M>, s: *mut c_void, out: *mut u8, size: usize) -> Outcome<()> {
    let snap = snapshot(inst, s)?;
    if size < snap.0.len() {
        return Err(Failure { status: Status::Error, message: format!("buffer of {size} bytes for a state of {}", snap.0.len()) });
    }
    slice_mut(out, snap.0.len(), "serialized state buffer")?.copy_from_slice(&snap.0);
    Ok(())
}

pub fn deserialize<M: Model>(inst: &mut Instance<M>, bytes: *const u8, size: usize, state: *mut *mut c_void) -> Outcome<()> {
    let data = slice(bytes, size, "serialized state")?.to_vec();
    let slot = slice_mut(state, 1, "FMU state pointer")?;
    // Check the bytes now, so a bad state fails here rather than at set-state.
    let mut probe = inst.probe();
    probe.restore_state(&data)?;
    if !slot[0].is_null() && inst.states.contains(&(slot[0] as usize)) {
        // SAFETY: registered addresses are live boxed snapshots; reuse as the standard allows.
        unsafe { (*(slot[0] as *mut Snapshot)).0 = data };
    } else {
        slot[0] = register(inst, data);
    }
    Ok(())
}

/// Frees an instance and the states it still holds.
pub fn free_instance<M: Model>(c: *mut c_void) {
    if c.is_null() {
        return;
    }
    let _mode = qlmpvic_control::linalg::standard();
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the instance was boxed by instantiate; the master frees it once.
        let inst = unsafe { Box::from_raw(c as *mut Instance<M>) };
        for s in &inst.states {
            drop(unsafe { Box::from_raw(*s as *mut Snapshot) });
        }
    }));
}

/// The `n` category names at `p` (fmiXSetDebugLogging).
pub fn categories(p: *const *const c_char, n: usize) -> Outcome<Vec<String>> {
    let names = slice(p, n, "categories")?;
    names.iter().map(|&c| c_str(c).ok_or_else(|| Failure { status: Status::Error, message: "a NULL or non-UTF-8 log category".into() })).collect()
}

/// The local path of an FMI 2 resource URI (file:///dir/ or file:/dir), percent-decoded.
pub fn uri_to_path(uri: &str) -> Option<std::path::PathBuf> {
    let rest = uri.strip_prefix("file://localhost").or_else(|| uri.strip_prefix("file://")).or_else(|| uri.strip_prefix("file:"))?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).unwrap_or("zz");
            if let Ok(v) = u8::from_str_radix(hex, 16) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    Some(std::path::PathBuf::from(String::from_utf8(out).ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn resource_uris_become_paths() {
        assert_eq!(uri_to_path("file:///tmp/a%20b/resources/").unwrap(), std::path::PathBuf::from("/tmp/a b/resources/"));
        assert_eq!(uri_to_path("file:/tmp/r").unwrap(), std::path::PathBuf::from("/tmp/r"));
        assert_eq!(uri_to_path("file://localhost/x").unwrap(), std::path::PathBuf::from("/x"));
        assert!(uri_to_path("http://x").is_none());
        assert_eq!(uri_to_path("file:///t/%2").unwrap(), std::path::PathBuf::from("/t/%2"));
    }

    /// The categories the description declares are the ones logged under, and
    /// SetDebugLogging's filter is honoured; an unknown name is an error.
    #[test]
    fn debug_logging_honours_the_declared_categories() {
        use std::sync::{Arc, Mutex};
        let seen: Arc<Mutex<Vec<String>>> = Arc::default();
        let log = seen.clone();
        let logger: crate::instance::Logger = Box::new(move |_, cat, _| log.lock().unwrap().push(cat.to_string()));
        let mut inst = Instance::<crate::controller::Controller>::new("t", None, logger, false);
        let description = crate::description::fmi2::<crate::controller::Controller>();
        for c in crate::instance::LOG_CATEGORIES {
            assert!(description.contains(&format!("<Category name=\"{c}\"/>")), "{c} not declared");
        }
        inst.log(Status::Ok, "event");
        inst.log(Status::Error, "error");
        assert_eq!(*seen.lock().unwrap(), ["logStatusError"], "events off, errors on at instantiation");
        let names = [c"logEvents".as_ptr(), c"logStatusError".as_ptr()];
        let named = categories(names.as_ptr(), 2).unwrap();
        inst.set_debug_logging(true, &named[..1]).unwrap();
        inst.set_debug_logging(false, &named[1..]).unwrap();
        seen.lock().unwrap().clear();
        inst.log(Status::Ok, "event");
        inst.log(Status::Error, "error");
        inst.log(Status::Warning, "warning");
        assert_eq!(*seen.lock().unwrap(), ["logEvents", "logStatusWarning"]);
        assert!(inst.set_debug_logging(true, &["logAll".to_string()]).is_err());
        inst.set_debug_logging(false, &[]).unwrap();
        seen.lock().unwrap().clear();
        inst.log(Status::Error, "error");
        assert!(seen.lock().unwrap().is_empty(), "all off");
    }
}
