//! An FMI co-simulation master for the controller FMU: `run --controller-fmu` loads
//! qlmpvic.fmu (FMI 2.0) or qlmpvic-fmi3.fmu (FMI 3.0) through its C API and uses it
//! as the high-level controller, so the simulator drives the very binary that other
//! tools load.
//!
//! Each `act` sets the inputs x, xdot, f_h, calls doStep over one control period and
//! reads the outputs: the FMU acts once per such step (see
//! `qlmpvic_control::fmi::instance`), exactly as the in-process controller does.

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::io::Read;
use std::path::{Path, PathBuf};

use libloading::{Library, Symbol};
use qlmpvic_control::{Action, ControllerStats, HighLevelController, Measurement, QlmpcConfig};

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

type Vr = c_uint;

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

/// The controller behind an FMU's C API.
pub struct FmuController {
    lib: Library,
    desc: Description,
    instance: *mut c_void,
    time: f64,
    period: f64,
    vr_in: [Vr; 3],
    vr_out: [Vr; 6],
    vr_counts: [Vr; 3],
    stats: ControllerStats,
    /// Measurements the FMU refused at SetReal (non-finite values): counted with the
    /// ones it rejected inside as unsafe input events.
    refused_inputs: u64,
    /// The last command that came out, held when a call fails.
    last: Action,
    _unpacked: Unpacked,
}

// SAFETY: the instance is used from one thread at a time (through &mut self).
unsafe impl Send for FmuController {}

fn ok(status: c_int, what: &str) -> Result<(), String> {
    if status <= 1 {
        Ok(())
    } else {
        Err(format!("{what} returned status {status}"))
    }
}

impl FmuController {
    /// Loads `fmu`, sets the parameters from `cfg` (control period, setpoint bounds,
    /// seed, learning) and the weights file (`None`: the FMU's own), and initialises.
    pub fn load(fmu: &Path, cfg: &QlmpcConfig, weights: Option<&Path>) -> Result<Self, String> {
        let unpacked = unpack(fmu)?;
        let xml = std::fs::read_to_string(unpacked.dir.join("modelDescription.xml")).map_err(|e| format!("{}: no modelDescription.xml: {e}", fmu.display()))?;
        let desc = Description::parse(&xml).map_err(|e| format!("{}: {e}", fmu.display()))?;
        let platform = if desc.version == FmiVersion::Two { "linux64" } else { "x86_64-linux" };
        let so = unpacked.dir.join("binaries").join(platform).join(format!("{}.so", desc.model_identifier));
        // SAFETY: loading the FMU's library runs its initialisers; that is what an FMU is for.
        let lib = unsafe { Library::new(&so) }.map_err(|e| format!("{}: {e}", so.display()))?;
        let vr = |n: &str| desc.vr(n);
        let vr_in = [vr("x")?, vr("xdot")?, vr("f_h")?];
        let vr_out = [vr("setpoint")?, vr("damping_ratio")?, vr("sontag_h1")?, vr("sontag_h2")?, vr("predicted_f_h")?, vr("ensemble_disagreement")?];
        let vr_counts = [vr("train_events")?, vr("unsafe_input_events")?, vr("control_steps")?];
        let resources = unpacked.dir.join("resources");
        let mut c = FmuController {
            lib,
            desc,
            instance: std::ptr::null_mut(),
            time: 0.0,
            period: cfg.control_period,
            vr_in,
            vr_out,
            vr_counts,
            stats: ControllerStats::default(),
            refused_inputs: 0,
            last: Action { setpoint: cfg.setpoint_bounds.mid(), damping_ratio: cfg.impedance.damping_ratio, stiffness: cfg.impedance.stiffness },
            _unpacked: unpacked,
        };
        c.instantiate(&resources)?;
        c.initialise(cfg, weights)?;
        Ok(c)
    }

    fn sym<T>(&self, name: &str) -> Result<Symbol<'_, T>, String> {
        // SAFETY: the FMI headers fix each function's signature; T is that signature.
        unsafe { self.lib.get(name.as_bytes()) }.map_err(|e| format!("the FMU lacks {name}: {e}"))
    }

    fn v2(&self) -> bool {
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

    fn set_reals(&self, vrs: &[Vr], v: &[f64]) -> Result<(), String> {
        let name = if self.v2() { "fmi2SetReal" } else { "fmi3SetFloat64" };
        ok(self.call_array(name, vrs, v.as_ptr() as *const c_void, v.len()), name)
    }

    fn call_array(&self, name: &str, vrs: &[Vr], values: *const c_void, n: usize) -> c_int {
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

    fn get_array(&self, name: &str, vrs: &[Vr], out: *mut c_void, n: usize) -> Result<(), String> {
        ok(self.call_array(name, vrs, out as *const c_void, n), name)
    }

    fn initialise(&mut self, cfg: &QlmpcConfig, weights: Option<&Path>) -> Result<(), String> {
        let d = &self.desc;
        let reals = [d.vr("control_period")?, d.vr("setpoint_min")?, d.vr("setpoint_max")?];
        self.set_reals(&reals, &[cfg.control_period, cfg.setpoint_bounds.lo, cfg.setpoint_bounds.hi])?;
        let seed = [i32::try_from(cfg.seed).map_err(|_| format!("seed {} does not fit the FMU's Int32", cfg.seed))?];
        let name = if self.v2() { "fmi2SetInteger" } else { "fmi3SetInt32" };
        ok(self.call_array(name, &[d.vr("seed")?], seed.as_ptr() as *const c_void, 1), name)?;
        let learning = d.vr("learning")?;
        self.set_bool(learning, cfg.learning)?;
        if let Some(w) = weights {
            let abs = std::fs::canonicalize(w).map_err(|e| format!("{}: {e}", w.display()))?;
            let s = CString::new(abs.display().to_string()).map_err(|_| "bad weights path")?;
            let p = [s.as_ptr()];
            let name = if self.v2() { "fmi2SetString" } else { "fmi3SetString" };
            ok(self.call_array(name, &[d.vr("weights_file")?], p.as_ptr() as *const c_void, 1), name)?;
        }
        let inst = self.instance;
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

    fn set_bool(&self, vr: Vr, on: bool) -> Result<(), String> {
        if self.v2() {
            let v = [on as c_int];
            ok(self.call_array("fmi2SetBoolean", &[vr], v.as_ptr() as *const c_void, 1), "fmi2SetBoolean")
        } else {
            let v = [on as u8];
            ok(self.call_array("fmi3SetBoolean", &[vr], v.as_ptr() as *const c_void, 1), "fmi3SetBoolean")
        }
    }

    /// One control period through the C API.
    fn step(&mut self, z: Measurement) -> Result<Action, String> {
        if let Err(e) = self.set_reals(&self.vr_in, &[z.x, z.xdot, z.f_h]) {
            self.refused_inputs += 1;
            self.stats.unsafe_input_events += 1;
            return Err(e);
        }
        let inst = self.instance;
        if self.v2() {
            type F = unsafe extern "C" fn(*mut c_void, f64, f64, c_int) -> c_int;
            ok(unsafe { self.sym::<F>("fmi2DoStep")?(inst, self.time, self.period, 1) }, "fmi2DoStep")?;
        } else {
            type F = unsafe extern "C" fn(*mut c_void, f64, f64, u8, *mut u8, *mut u8, *mut u8, *mut f64) -> c_int;
            let (mut a, mut b, mut c, mut t) = (0u8, 0u8, 0u8, 0.0);
            ok(unsafe { self.sym::<F>("fmi3DoStep")?(inst, self.time, self.period, 1, &mut a, &mut b, &mut c, &mut t) }, "fmi3DoStep")?;
        }
        self.time += self.period;
        let mut out = [0.0f64; 6];
        let get = if self.v2() { "fmi2GetReal" } else { "fmi3GetFloat64" };
        self.get_array(get, &self.vr_out, out.as_mut_ptr() as *mut c_void, 6)?;
        let mut counts = [0i32; 3];
        let get = if self.v2() { "fmi2GetInteger" } else { "fmi3GetInt32" };
        self.get_array(get, &self.vr_counts, counts.as_mut_ptr() as *mut c_void, 3)?;
        self.stats.sontag_h = [out[2], out[3]];
        self.stats.predicted_f_h = out[4];
        self.stats.ensemble_disagreement = out[5];
        self.stats.train_events = counts[0].max(0) as u64;
        self.stats.unsafe_input_events = counts[1].max(0) as u64 + self.refused_inputs;
        self.stats.control_steps = counts[2].max(0) as u64;
        Ok(Action { setpoint: out[0], damping_ratio: out[1], stiffness: self.last.stiffness })
    }
}

impl HighLevelController for FmuController {
    fn name(&self) -> &'static str {
        "qlmpvic-fmu"
    }

    /// A failing FMU call is reported and the last command is held; a measurement the
    /// FMU refused is held silently (counted as an unsafe input, the period not stepped).
    fn act(&mut self, z: Measurement) -> Action {
        let t0 = std::time::Instant::now();
        let refused = self.refused_inputs;
        let u = match self.step(z) {
            Ok(u) if u.setpoint.is_finite() && u.damping_ratio.is_finite() => u,
            Ok(_) => self.last,
            Err(_) if self.refused_inputs > refused => self.last,
            Err(e) => {
                eprintln!("FMU controller: {e}");
                self.last
            }
        };
        self.last = u;
        self.stats.act_times.record(t0.elapsed().as_secs_f64() * 1e3);
        u
    }

    fn set_learning(&mut self, on: bool) {
        if let Ok(vr) = self.desc.vr("learning") {
            if let Err(e) = self.set_bool(vr, on) {
                eprintln!("FMU controller: {e}");
            }
        }
    }

    fn stats(&self) -> ControllerStats {
        self.stats
    }
}

impl Drop for FmuController {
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
        let xml = qlmpvic_control::fmi::description::fmi3();
        let d = Description::parse(&xml).unwrap();
        assert_eq!(d.version, FmiVersion::Three);
        assert_eq!(d.model_identifier, "qlmpvic");
        assert_eq!(d.token, qlmpvic_control::fmi::token());
        assert_eq!(d.vr("setpoint").unwrap(), 10);
        assert_eq!(d.variables.len(), qlmpvic_control::fmi::variables::VARIABLES.len());
        let d2 = Description::parse(&qlmpvic_control::fmi::description::fmi2()).unwrap();
        assert_eq!((d2.version, d2.vr("weights_file").unwrap()), (FmiVersion::Two, 122));
        assert!(Description::parse("<fmiModelDescription fmiVersion=\"1.0\">").is_err());
    }
}
