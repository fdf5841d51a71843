//! An FMI co-simulation master for the FMUs of this project: [`Fmu`] loads an archive
//! (FMI 2.0 or 3.0) through its C API; [`FmuController`] drives the controller FMU as
//! the high-level controller of `qlmpvic run --controller-fmu`, so the simulator runs
//! the very binary other tools load.

mod controller;

pub use controller::FmuController;

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::io::Read;
use std::path::{Path, PathBuf};

use libloading::{Library, Symbol};

/// Which FMI the archive declares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    Two,
    Three,
}

/// What the master reads from modelDescription.xml.
#[derive(Clone, Debug)]
pub struct Description {
    pub version: FmiVersion,
    pub model_identifier: String,
    pub token: String,
    /// (name, value reference) of every variable.
    pub variables: Vec<(String, u32)>,
}

/// The value of `name="..."` in `tag` (attributes of one element).
fn attribute(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(tag[start..end].replace("&quot;", "\"").replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&"))
}

impl Description {
    /// Parses the few things a master needs; enough for well-formed descriptions.
    pub fn parse(xml: &str) -> Result<Self, String> {
        let root_at = xml.find("<fmiModelDescription").ok_or("no fmiModelDescription element")?;
        let root = &xml[root_at..root_at + xml[root_at..].find('>').ok_or("unterminated root element")?];
        let version = match attribute(root, "fmiVersion").as_deref() {
            Some(v) if v.starts_with("2.") => FmiVersion::Two,
            Some(v) if v.starts_with("3.") => FmiVersion::Three,
            v => return Err(format!("unsupported fmiVersion {v:?}")),
        };
        let token_name = if version == FmiVersion::Two { "guid" } else { "instantiationToken" };
        let token = attribute(root, token_name).ok_or(format!("no {token_name}"))?;
        let cs_at = xml.find("<CoSimulation").ok_or("not a co-simulation FMU")?;
        let cs = &xml[cs_at..cs_at + xml[cs_at..].find('>').unwrap_or(0)];
        let model_identifier = attribute(cs, "modelIdentifier").ok_or("no modelIdentifier")?;
        let mut variables = Vec::new();
        let mut rest = xml;
        while let Some(p) = rest.find(" valueReference=\"") {
            let open = rest[..p].rfind('<').ok_or("bad variable element")?;
            let close = p + rest[p..].find('>').ok_or("unterminated variable element")?;
            let tag = &rest[open..close];
            if let (Some(name), Some(vr)) = (attribute(tag, "name"), attribute(tag, "valueReference")) {
                variables.push((name, vr.parse().map_err(|_| format!("bad valueReference {vr}"))?));
            }
            rest = &rest[close..];
        }
        Ok(Description { version, model_identifier, token, variables })
    }

    pub fn vr(&self, name: &str) -> Result<u32, String> {
        self.variables.iter().find(|(n, _)| n == name).map(|(_, v)| *v).ok_or(format!("the FMU has no variable '{name}'"))
    }
}

/// An unpacked FMU, removed from disk when dropped.
struct Unpacked {
    dir: PathBuf,
}

impl Drop for Unpacked {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn unpack(fmu: &Path) -> Result<Unpacked, String> {
    let file = std::fs::File::open(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| format!("{}: not an FMU archive: {e}", fmu.display()))?;
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("qlmpvic-fmu-{}-{n}", std::process::id()));
    let out = Unpacked { dir };
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(|e| format!("{}: {e}", fmu.display()))?;
        let Some(rel) = entry.enclosed_name() else {
            continue;
        };
        let path = out.dir.join(rel);
        if entry.is_dir() {
            std::fs::create_dir_all(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            continue;
        }
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
        }
        let mut bytes = Vec::new();
        entry.read_to_end(&mut bytes).map_err(|e| format!("{}: {e}", fmu.display()))?;
        std::fs::write(&path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(out)
}

pub type Vr = c_uint;

/// Prints the FMU's log messages. FMI 2's logger is C-variadic, which Rust cannot
/// define; on x86-64 System V the first variadic argument travels in the register of
/// a sixth fixed one, so this reads it when the format is exactly "%s" (what the
/// qlmpvic FMU passes) and prints the bare format otherwise.
unsafe extern "C" fn log2(_env: *mut c_void, name: *const c_char, status: c_int, _cat: *const c_char, fmt: *const c_char, arg: *const c_char) {
    let s = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            CStr::from_ptr(p).to_string_lossy().into_owned()
        }
    };
    let fmt = s(fmt);
    let msg = if fmt == "%s" { s(arg) } else { fmt };
    if status != 0 {
        eprintln!("FMU {} [{status}]: {msg}", s(name));
    }
}

unsafe extern "C" fn log3(_env: *mut c_void, status: c_int, _cat: *const c_char, msg: *const c_char) {
    if status != 0 && !msg.is_null() {
        eprintln!("FMU [{status}]: {}", CStr::from_ptr(msg).to_string_lossy());
    }
}

#[repr(C)]
struct Callbacks2 {
    logger: unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, *const c_char),
    allocate: unsafe extern "C" fn(usize, usize) -> *mut c_void,
    free: unsafe extern "C" fn(*mut c_void),
    step_finished: *mut c_void,
    env: *mut c_void,
}

unsafe extern "C" fn alloc(n: usize, size: usize) -> *mut c_void {
    libc_calloc(n, size)
}
unsafe extern "C" fn dealloc(p: *mut c_void) {
    libc_free(p)
}
extern "C" {
    #[link_name = "calloc"]
    fn libc_calloc(n: usize, size: usize) -> *mut c_void;
    #[link_name = "free"]
    fn libc_free(p: *mut c_void);
}

static CALLBACKS2: Callbacks2 = Callbacks2 { logger: log2, allocate: alloc, free: dealloc, step_finished: std::ptr::null_mut(), env: std::ptr::null_mut() };
// SAFETY: the table is immutable and holds only function pointers and NULLs.
unsafe impl Sync for Callbacks2 {}

/// A loaded and instantiated FMU; terminated and freed when dropped.
pub struct Fmu {
    lib: Library,
    pub desc: Description,
    instance: *mut c_void,
    /// The communication time reached.
    pub time: f64,
    _unpacked: Unpacked,
}

// SAFETY: the instance is used from one thread at a time (through &mut self).
unsafe impl Send for Fmu {}

pub(crate) fn ok(status: c_int, what: &str) -> Result<(), String> {
    if status <= 1 {
        Ok(())
    } else {
        Err(format!("{what} returned status {status}"))
    }
}

impl Fmu {
    /// Unpacks `fmu`, loads its library for the description's FMI version and instantiates it.
    pub fn load(fmu: &Path) -> Result<Self, String> {
        let unpacked = unpack(fmu)?;
        let xml = std::fs::read_to_string(unpacked.dir.join("modelDescription.xml")).map_err(|e| format!("{}: no modelDescription.xml: {e}", fmu.display()))?;
        let desc = Description::parse(&xml).map_err(|e| format!("{}: {e}", fmu.display()))?;
        let platform = if desc.version == FmiVersion::Two { "linux64" } else { "x86_64-linux" };
        let so = unpacked.dir.join("binaries").join(platform).join(format!("{}.so", desc.model_identifier));
        // SAFETY: loading the FMU's library runs its initialisers; that is what an FMU is for.
        let lib = unsafe { Library::new(&so) }.map_err(|e| format!("{}: {e}", so.display()))?;
        let resources = unpacked.dir.join("resources");
        let mut f = Fmu { lib, desc, instance: std::ptr::null_mut(), time: 0.0, _unpacked: unpacked };
        f.instantiate(&resources)?;
        Ok(f)
    }

    fn sym<T>(&self, name: &str) -> Result<Symbol<'_, T>, String> {
        // SAFETY: the FMI headers fix each function's signature; T is that signature.
        unsafe { self.lib.get(name.as_bytes()) }.map_err(|e| format!("the FMU lacks {name}: {e}"))
    }

    pub fn v2(&self) -> bool {
        self.desc.version == FmiVersion::Two
    }

    fn instantiate(&mut self, resources: &Path) -> Result<(), String> {
        let name = CString::new("qlmpvic-sim").unwrap();
        let token = CString::new(self.desc.token.clone()).map_err(|_| "bad token")?;
        self.instance = if self.v2() {
            type F = unsafe extern "C" fn(*const c_char, c_int, *const c_char, *const c_char, *const Callbacks2, c_int, c_int) -> *mut c_void;
            let uri = CString::new(format!("file://{}/", resources.display())).map_err(|_| "bad path")?;
            let f = self.sym::<F>("fmi2Instantiate")?;
            unsafe { f(name.as_ptr(), 1, token.as_ptr(), uri.as_ptr(), &CALLBACKS2, 0, 0) }
        } else {
            type F = unsafe extern "C" fn(
                *const c_char,
                *const c_char,
                *const c_char,
                u8,
                u8,
                u8,
                u8,
                *const Vr,
                usize,
                *mut c_void,
                unsafe extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char),
                *mut c_void,
            ) -> *mut c_void;
            let path = CString::new(format!("{}/", resources.display())).map_err(|_| "bad path")?;
            let f = self.sym::<F>("fmi3InstantiateCoSimulation")?;
            unsafe { f(name.as_ptr(), token.as_ptr(), path.as_ptr(), 0, 0, 0, 0, std::ptr::null(), 0, std::ptr::null_mut(), log3, std::ptr::null_mut()) }
        };
        if self.instance.is_null() {
            return Err("the FMU refused to instantiate".into());
        }
        Ok(())
    }

    pub fn set_reals(&self, vrs: &[Vr], v: &[f64]) -> Result<(), String> {
        let name = if self.v2() { "fmi2SetReal" } else { "fmi3SetFloat64" };
        ok(self.call_array(name, vrs, v.as_ptr() as *const c_void, v.len()), name)
    }

    pub fn call_array(&self, name: &str, vrs: &[Vr], values: *const c_void, n: usize) -> c_int {
        if self.v2() {
            type F = unsafe extern "C" fn(*mut c_void, *const Vr, usize, *const c_void) -> c_int;
            match self.sym::<F>(name) {
                Ok(f) => unsafe { f(self.instance, vrs.as_ptr(), vrs.len(), values) },
                Err(_) => 3,
            }
        } else {
            type F = unsafe extern "C" fn(*mut c_void, *const Vr, usize, *const c_void, usize) -> c_int;
            match self.sym::<F>(name) {
                Ok(f) => unsafe { f(self.instance, vrs.as_ptr(), vrs.len(), values, n) },
                Err(_) => 3,
            }
        }
    }

    pub fn get_array(&self, name: &str, vrs: &[Vr], out: *mut c_void, n: usize) -> Result<(), String> {
        ok(self.call_array(name, vrs, out as *const c_void, n), name)
    }

    pub fn set_bool(&self, vr: Vr, on: bool) -> Result<(), String> {
        if self.v2() {
            let v = [on as c_int];
            ok(self.call_array("fmi2SetBoolean", &[vr], v.as_ptr() as *const c_void, 1), "fmi2SetBoolean")
        } else {
            let v = [on as u8];
            ok(self.call_array("fmi3SetBoolean", &[vr], v.as_ptr() as *const c_void, 1), "fmi3SetBoolean")
        }
    }

    /// Sets Integer (FMI 3: Int32) values.
    pub fn set_ints(&self, vrs: &[Vr], v: &[i32]) -> Result<(), String> {
        let name = if self.v2() { "fmi2SetInteger" } else { "fmi3SetInt32" };
        ok(self.call_array(name, vrs, v.as_ptr() as *const c_void, v.len()), name)
    }

    /// Sets one String value.
    pub fn set_string(&self, vr: Vr, v: &str) -> Result<(), String> {
        let s = CString::new(v).map_err(|_| format!("a NUL in the string {v:?}"))?;
        let p = [s.as_ptr()];
        let name = if self.v2() { "fmi2SetString" } else { "fmi3SetString" };
        ok(self.call_array(name, &[vr], p.as_ptr() as *const c_void, 1), name)
    }

    /// Gets Real (FMI 3: Float64) values.
    pub fn get_reals(&self, vrs: &[Vr], out: &mut [f64]) -> Result<(), String> {
        let get = if self.v2() { "fmi2GetReal" } else { "fmi3GetFloat64" };
        self.get_array(get, vrs, out.as_mut_ptr() as *mut c_void, out.len())
    }

    /// Gets Integer (FMI 3: Int32) values.
    pub fn get_ints(&self, vrs: &[Vr], out: &mut [i32]) -> Result<(), String> {
        let get = if self.v2() { "fmi2GetInteger" } else { "fmi3GetInt32" };
        self.get_array(get, vrs, out.as_mut_ptr() as *mut c_void, out.len())
    }

    /// Initialisation at t = 0: setup, enter and exit initialization mode.
    pub fn initialise(&mut self) -> Result<(), String> {
        let inst = self.instance;
        self.time = 0.0;
        if self.v2() {
            type Setup = unsafe extern "C" fn(*mut c_void, c_int, f64, f64, c_int, f64) -> c_int;
            type Plain = unsafe extern "C" fn(*mut c_void) -> c_int;
            ok(unsafe { self.sym::<Setup>("fmi2SetupExperiment")?(inst, 0, 0.0, 0.0, 0, 0.0) }, "fmi2SetupExperiment")?;
            ok(unsafe { self.sym::<Plain>("fmi2EnterInitializationMode")?(inst) }, "fmi2EnterInitializationMode")?;
            ok(unsafe { self.sym::<Plain>("fmi2ExitInitializationMode")?(inst) }, "fmi2ExitInitializationMode")
        } else {
            type Enter = unsafe extern "C" fn(*mut c_void, u8, f64, f64, u8, f64) -> c_int;
            type Plain = unsafe extern "C" fn(*mut c_void) -> c_int;
            ok(unsafe { self.sym::<Enter>("fmi3EnterInitializationMode")?(inst, 0, 0.0, 0.0, 0, 0.0) }, "fmi3EnterInitializationMode")?;
            ok(unsafe { self.sym::<Plain>("fmi3ExitInitializationMode")?(inst) }, "fmi3ExitInitializationMode")
        }
    }

    /// One communication step of `h` from the time reached.
    pub fn do_step(&mut self, h: f64) -> Result<(), String> {
        let inst = self.instance;
        if self.v2() {
            type F = unsafe extern "C" fn(*mut c_void, f64, f64, c_int) -> c_int;
            ok(unsafe { self.sym::<F>("fmi2DoStep")?(inst, self.time, h, 1) }, "fmi2DoStep")?;
        } else {
            type F = unsafe extern "C" fn(*mut c_void, f64, f64, u8, *mut u8, *mut u8, *mut u8, *mut f64) -> c_int;
            let (mut a, mut b, mut c, mut t) = (0u8, 0u8, 0u8, 0.0);
            ok(unsafe { self.sym::<F>("fmi3DoStep")?(inst, self.time, h, 1, &mut a, &mut b, &mut c, &mut t) }, "fmi3DoStep")?;
        }
        self.time += h;
        Ok(())
    }
}

/// Loads `fmu`, initialises it with its start values and takes one step of its
/// default experiment's size: what `qlmpvic fmu` checks of every archive it writes.
pub fn check_loads(fmu: &Path) -> Result<(), String> {
    let mut f = Fmu::load(fmu)?;
    f.initialise()?;
    f.do_step(1e-3)
}

impl Drop for Fmu {
    fn drop(&mut self) {
        if self.instance.is_null() {
            return;
        }
        type Plain = unsafe extern "C" fn(*mut c_void) -> c_int;
        type Free = unsafe extern "C" fn(*mut c_void);
        let (term, free) = if self.v2() { ("fmi2Terminate", "fmi2FreeInstance") } else { ("fmi3Terminate", "fmi3FreeInstance") };
        if let Ok(f) = self.sym::<Plain>(term) {
            unsafe { f(self.instance) };
        }
        if let Ok(f) = self.sym::<Free>(free) {
            unsafe { f(self.instance) };
        }
        self.instance = std::ptr::null_mut();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn description_parser_reads_what_the_master_needs() {
        let xml = crate::description::fmi3::<crate::controller::Controller>();
        let d = Description::parse(&xml).unwrap();
        assert_eq!(d.version, FmiVersion::Three);
        assert_eq!(d.model_identifier, "qlmpvic");
        assert_eq!(d.token, <crate::controller::Controller as crate::Model>::token());
        assert_eq!(d.vr("setpoint").unwrap(), 10);
        assert_eq!(d.variables.len(), crate::controller::VARIABLES.len());
        let d2 = Description::parse(&crate::description::fmi2::<crate::controller::Controller>()).unwrap();
        assert_eq!((d2.version, d2.vr("weights_file").unwrap()), (FmiVersion::Two, 122));
        assert!(Description::parse("<fmiModelDescription fmiVersion=\"1.0\">").is_err());
    }
}
