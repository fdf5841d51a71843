//! The FMI 2.0 co-simulation C API: all 34 functions a master resolves. Each is a
//! thin translation onto [`Instance`]; the ones a co-simulation FMU without
//! derivatives does not support return fmi2Error with a log message.

use std::ffi::{c_char, c_int, c_uint, c_void, CString};

use crate::instance::Status;

pub type Component = *mut c_void;
pub type Vr = c_uint;
pub type Logger = Option<unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, ...)>;

/// fmi2CallbackFunctions.
#[repr(C)]
pub struct CallbackFunctions {
    pub logger: Logger,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, c_int)>,
    pub component_environment: *mut c_void,
}

pub const CO_SIMULATION: c_int = 1;

pub fn logger_of(name: &str, logger: Logger, env: *mut c_void) -> Box<dyn Fn(Status, &str, &str)> {
    let name = CString::new(name.replace('\0', "")).unwrap_or_default();
    let env = env as usize;
    Box::new(move |status, category, message| {
        if let Some(log) = logger {
            let cat = CString::new(category).unwrap_or_default();
            let msg = CString::new(message.replace('\0', "")).unwrap_or_default();
            // "%s" keeps a '%' in the message from being read as a format.
            unsafe { log(env as *mut c_void, name.as_ptr(), status as c_int, cat.as_ptr(), c"%s".as_ptr(), msg.as_ptr()) };
        }
    })
}

/// Defines `pub mod fmi2` with every fmi2* C function of the FMU of model `$model`
/// (call it once, in the FMU's cdylib crate).
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        #[allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments, unused_imports)]
        pub mod fmi2 {
            use std::ffi::{c_char, c_int, c_uint, c_void};
            use $crate::ffi::{self, get_values, set_values, slice, slice_mut, ERROR, OK};
            use $crate::fmi2::{logger_of, CallbackFunctions, Component, Vr, CO_SIMULATION};
            use $crate::instance::{Failure, Status};
            use $crate::variables::{Type, Value};
            type M = $model;
            type Instance = $crate::instance::Instance<M>;

            fn with_instance(c: *mut c_void, what: &str, f: impl FnOnce(&mut Instance) -> $crate::instance::Outcome<()>) -> c_int {
                ffi::with_instance::<M>(c, what, f)
            }

            fn token() -> String {
                <M as $crate::model::Model>::token()
            }

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                c"default".as_ptr()
            }

            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                c"2.0".as_ptr()
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                instance_name: *const c_char,
                fmu_type: c_int,
                guid: *const c_char,
                resource_location: *const c_char,
                functions: *const CallbackFunctions,
                _visible: c_int,
                logging_on: c_int,
            ) -> Component {
                ffi::guarded(std::ptr::null_mut(), || {
                    let (logger, env) = match unsafe { functions.as_ref() } {
                        Some(f) => (f.logger, f.component_environment),
                        None => (None, std::ptr::null_mut()),
                    };
                    let name = ffi::c_str(instance_name).unwrap_or_default();
                    let log = logger_of(&name, logger, env);
                    let refuse = |msg: String| {
                        log(Status::Error, "logStatusError", &msg);
                        std::ptr::null_mut()
                    };
                    if instance_name.is_null() || name.is_empty() {
                        return refuse("fmi2Instantiate: the instance name is missing".into());
                    }
                    if fmu_type != CO_SIMULATION {
                        return refuse(format!("{name}: this FMU supports co-simulation only (fmuType {fmu_type})"));
                    }
                    match ffi::c_str(guid) {
                        Some(g) if g == token() => {}
                        g => return refuse(format!("{name}: GUID {g:?} does not match this binary's {}", token())),
                    }
                    let resources = ffi::c_str(resource_location).and_then(|u| ffi::uri_to_path(&u));
                    Box::into_raw(Box::new(Instance::new(&name, resources, log, logging_on != 0))) as Component
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
                ffi::free_instance::<M>(c)
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(c: Component, on: c_int, n: usize, categories: *const *const c_char) -> c_int {
                with_instance(c, "fmi2SetDebugLogging", |i| {
                    let names = ffi::categories(categories, n)?;
                    i.set_debug_logging(on != 0, &names)
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: Component,
                _tolerance_defined: c_int,
                _tolerance: f64,
                start_time: f64,
                _stop_time_defined: c_int,
                _stop_time: f64,
            ) -> c_int {
                with_instance(c, "fmi2SetupExperiment", |i| i.set_start_time(start_time))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Component) -> c_int {
                with_instance(c, "fmi2EnterInitializationMode", |i| i.enter_initialization())
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Component) -> c_int {
                with_instance(c, "fmi2ExitInitializationMode", |i| i.exit_initialization())
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: Component) -> c_int {
                with_instance(c, "fmi2Terminate", |i| i.terminate())
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: Component) -> c_int {
                with_instance(c, "fmi2Reset", |i| {
                    i.reset();
                    Ok(())
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(c: Component, vr: *const Vr, n: usize, v: *mut f64) -> c_int {
                with_instance(c, "fmi2GetReal", |i| {
                    let out = slice_mut(v, n, "value array")?;
                    get_values(i, slice(vr, n, "value references")?, out, Type::Real, |x| if let Value::Real(r) = x { *r } else { 0.0 })
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(c: Component, vr: *const Vr, n: usize, v: *mut c_int) -> c_int {
                with_instance(c, "fmi2GetInteger", |i| {
                    let out = slice_mut(v, n, "value array")?;
                    get_values(i, slice(vr, n, "value references")?, out, Type::Integer, |x| if let Value::Integer(k) = x { *k } else { 0 })
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(c: Component, vr: *const Vr, n: usize, v: *mut c_int) -> c_int {
                with_instance(c, "fmi2GetBoolean", |i| {
                    let out = slice_mut(v, n, "value array")?;
                    get_values(i, slice(vr, n, "value references")?, out, Type::Boolean, |x| matches!(x, Value::Boolean(true)) as c_int)
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(c: Component, vr: *const Vr, n: usize, v: *mut *const c_char) -> c_int {
                with_instance(c, "fmi2GetString", |i| {
                    let out = slice_mut(v, n, "value array")?;
                    for (o, r) in out.iter_mut().zip(slice(vr, n, "value references")?) {
                        *o = i.get_string(*r)?;
                    }
                    Ok(())
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(c: Component, vr: *const Vr, n: usize, v: *const f64) -> c_int {
                with_instance(c, "fmi2SetReal", |i| set_values(i, slice(vr, n, "value references")?, slice(v, n, "values")?, |x| Value::Real(*x)))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(c: Component, vr: *const Vr, n: usize, v: *const c_int) -> c_int {
                with_instance(c, "fmi2SetInteger", |i| set_values(i, slice(vr, n, "value references")?, slice(v, n, "values")?, |x| Value::Integer(*x)))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(c: Component, vr: *const Vr, n: usize, v: *const c_int) -> c_int {
                with_instance(c, "fmi2SetBoolean", |i| set_values(i, slice(vr, n, "value references")?, slice(v, n, "values")?, |x| Value::Boolean(*x != 0)))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(c: Component, vr: *const Vr, n: usize, v: *const *const c_char) -> c_int {
                with_instance(c, "fmi2SetString", |i| {
                    let strings = slice(v, n, "values")?;
                    let mut owned = Vec::with_capacity(n);
                    for s in strings {
                        owned.push(ffi::c_str(*s).ok_or(Failure { status: Status::Error, message: "a string value is NULL".into() })?);
                    }
                    set_values(i, slice(vr, n, "value references")?, &owned, |x| Value::String(x.clone()))
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(c: Component, state: *mut *mut c_void) -> c_int {
                with_instance(c, "fmi2GetFMUstate", |i| ffi::get_state(i, state))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(c: Component, state: *mut c_void) -> c_int {
                with_instance(c, "fmi2SetFMUstate", |i| ffi::set_state(i, state))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(c: Component, state: *mut *mut c_void) -> c_int {
                with_instance(c, "fmi2FreeFMUstate", |i| ffi::free_state(i, state))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: Component, state: *mut c_void, size: *mut usize) -> c_int {
                with_instance(c, "fmi2SerializedFMUstateSize", |i| ffi::serialized_size(i, state, size))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(c: Component, state: *mut c_void, bytes: *mut u8, size: usize) -> c_int {
                with_instance(c, "fmi2SerializeFMUstate", |i| ffi::serialize(i, state, bytes, size))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(c: Component, bytes: *const u8, size: usize, state: *mut *mut c_void) -> c_int {
                with_instance(c, "fmi2DeSerializeFMUstate", |i| ffi::deserialize(i, bytes, size, state))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: Component,
                _unknowns: *const Vr,
                _n_unknowns: usize,
                _knowns: *const Vr,
                _n_knowns: usize,
                _dv_known: *const f64,
                _dv_unknown: *mut f64,
            ) -> c_int {
                ffi::unsupported::<M>(c, "fmi2GetDirectionalDerivative")
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(c: Component, _vr: *const Vr, _n: usize, _o: *const c_int, _v: *const f64) -> c_int {
                ffi::unsupported::<M>(c, "fmi2SetRealInputDerivatives")
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(c: Component, _vr: *const Vr, _n: usize, _o: *const c_int, _v: *mut f64) -> c_int {
                ffi::unsupported::<M>(c, "fmi2GetRealOutputDerivatives")
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(c: Component, t: f64, h: f64, _no_set_prior: c_int) -> c_int {
                with_instance(c, "fmi2DoStep", |i| i.do_step(t, h))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: Component) -> c_int {
                ffi::unsupported::<M>(c, "fmi2CancelStep (doStep never returns fmi2Pending)")
            }

            /// fmi2StatusKind values.
            const DO_STEP_STATUS: c_int = 0;
            const PENDING_STATUS: c_int = 1;
            const LAST_SUCCESSFUL_TIME: c_int = 2;
            const TERMINATED: c_int = 3;

            fn status_query<T>(c: Component, what: &str, kind: c_int, out: *mut T, answer: impl Fn(&Instance, c_int) -> Option<T>) -> c_int {
                with_instance(c, what, |i| {
                    let slot = slice_mut(out, 1, "status pointer")?;
                    match answer(i, kind) {
                        Some(v) => {
                            slot[0] = v;
                            Ok(())
                        }
                        None => Err(Failure { status: Status::Discard, message: format!("{what}: status kind {kind} is not available") }),
                    }
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(c: Component, kind: c_int, value: *mut c_int) -> c_int {
                // doStep completes synchronously: its status is always known and never pending.
                status_query(c, "fmi2GetStatus", kind, value, |_, k| (k == DO_STEP_STATUS || k == PENDING_STATUS).then_some(OK))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(c: Component, kind: c_int, value: *mut f64) -> c_int {
                status_query(c, "fmi2GetRealStatus", kind, value, |i, k| (k == LAST_SUCCESSFUL_TIME).then(|| i.time()))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(c: Component, kind: c_int, value: *mut c_int) -> c_int {
                status_query(c, "fmi2GetIntegerStatus", kind, value, |_, _| None)
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(c: Component, kind: c_int, value: *mut c_int) -> c_int {
                // The FMU never asks the master to stop.
                status_query(c, "fmi2GetBooleanStatus", kind, value, |_, k| (k == TERMINATED).then_some(0))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(c: Component, kind: c_int, value: *mut *const c_char) -> c_int {
                status_query(c, "fmi2GetStringStatus", kind, value, |_, _| None)
            }

            /// The status codes' numeric values are shared with FMI 3; this keeps them checked.
            const _: () = assert!(ERROR == 3 && OK == 0);
        }
    };
}
