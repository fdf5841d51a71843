//! The FMI 3.0 co-simulation C API: all 75 functions a master resolves. The
//! co-simulation subset works on [`Instance`]; model exchange, scheduled execution,
//! clocks, event mode, derivatives and the types this FMU has no variables of
//! return fmi3Error with a log message (instantiating those kinds returns NULL).

use std::ffi::{c_char, c_int, c_uint, c_void, CString};

use crate::instance::Status;

pub type Inst = *mut c_void;
pub type Vr = c_uint;
/// fmi3Boolean is C's bool; read as a byte so that any value a master passes is defined.
pub type Bool = u8;
pub type LogMessage = Option<unsafe extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char)>;

pub fn logger_of(logger: LogMessage, env: *mut c_void) -> Box<dyn Fn(Status, &str, &str)> {
    let env = env as usize;
    Box::new(move |status, category, message| {
        if let Some(log) = logger {
            let cat = CString::new(category).unwrap_or_default();
            let msg = CString::new(message.replace('\0', "")).unwrap_or_default();
            unsafe { log(env as *mut c_void, status as c_int, cat.as_ptr(), msg.as_ptr()) };
        }
    })
}

/// Getters and setters of types this FMU has no variables of: fine for no
/// references, an error naming the first reference otherwise.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_no_variables_of_type {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: Inst, vr: *const Vr, n: usize, $($arg: $ty),*) -> c_int {
            $(let _ = $arg;)*
            with_instance(c, stringify!($name), |_| {
                let vrs = slice(vr, n, "value references")?;
                match vrs.first() {
                    None => Ok(()),
                    Some(r) => Err(Failure {
                        status: Status::Error,
                        message: format!("{}: value reference {r} is not a variable of this type", stringify!($name)),
                    }),
                }
            })
        }
    )*};
}

/// Functions of interfaces this FMU does not implement.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_unsupported {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: Inst, $($arg: $ty),*) -> c_int {
            $(let _ = $arg;)*
            ffi::unsupported::<M>(c, stringify!($name))
        }
    )*};
}

/// Defines `pub mod fmi3` with every fmi3* C function of the FMU of model `$model`
/// (call it once, in the FMU's cdylib crate).
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        #[allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments, unused_imports)]
        pub mod fmi3 {
            use std::ffi::{c_char, c_int, c_uint, c_void};
            use $crate::ffi::{self, get_values, set_values, slice, slice_mut, OK};
            use $crate::fmi3::{logger_of, Bool, Inst, LogMessage, Vr};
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
            pub extern "C" fn fmi3GetVersion() -> *const c_char {
                c"3.0".as_ptr()
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(c: Inst, on: Bool, n: usize, categories: *const *const c_char) -> c_int {
                with_instance(c, "fmi3SetDebugLogging", |i| {
                    let names = ffi::categories(categories, n)?;
                    i.set_debug_logging(on != 0, &names)
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                instance_name: *const c_char,
                instantiation_token: *const c_char,
                resource_path: *const c_char,
                _visible: Bool,
                logging_on: Bool,
                event_mode_used: Bool,
                _early_return_allowed: Bool,
                _required_intermediate: *const Vr,
                _n_required_intermediate: usize,
                env: *mut c_void,
                log_message: LogMessage,
                _intermediate_update: *mut c_void,
            ) -> Inst {
                ffi::guarded(std::ptr::null_mut(), || {
                    let log = logger_of(log_message, env);
                    let name = ffi::c_str(instance_name).unwrap_or_default();
                    let refuse = |msg: String| {
                        log(Status::Error, "logStatusError", &msg);
                        std::ptr::null_mut()
                    };
                    if name.is_empty() {
                        return refuse("fmi3InstantiateCoSimulation: the instance name is missing".into());
                    }
                    match ffi::c_str(instantiation_token) {
                        Some(t) if t == token() => {}
                        t => return refuse(format!("{name}: instantiation token {t:?} does not match this binary's {}", token())),
                    }
                    if event_mode_used != 0 {
                        return refuse(format!("{name}: this FMU has no event mode (hasEventMode=\"false\")"));
                    }
                    let resources = ffi::c_str(resource_path).filter(|p| !p.is_empty()).map(std::path::PathBuf::from);
                    Box::into_raw(Box::new(Instance::new(&name, resources, log, logging_on != 0))) as Inst
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                _name: *const c_char,
                _token: *const c_char,
                _resource_path: *const c_char,
                _visible: Bool,
                _logging_on: Bool,
                env: *mut c_void,
                log_message: LogMessage,
            ) -> Inst {
                ffi::guarded(std::ptr::null_mut(), || {
                    logger_of(log_message, env)(Status::Error, "logStatusError", "this FMU supports co-simulation only");
                    std::ptr::null_mut()
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                _name: *const c_char,
                _token: *const c_char,
                _resource_path: *const c_char,
                _visible: Bool,
                _logging_on: Bool,
                env: *mut c_void,
                log_message: LogMessage,
                _clock_update: *mut c_void,
                _lock_preemption: *mut c_void,
                _unlock_preemption: *mut c_void,
            ) -> Inst {
                ffi::guarded(std::ptr::null_mut(), || {
                    logger_of(log_message, env)(Status::Error, "logStatusError", "this FMU supports co-simulation only");
                    std::ptr::null_mut()
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: Inst) {
                ffi::free_instance::<M>(c)
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: Inst,
                _tolerance_defined: Bool,
                _tolerance: f64,
                start_time: f64,
                _stop_time_defined: Bool,
                _stop_time: f64,
            ) -> c_int {
                with_instance(c, "fmi3EnterInitializationMode", |i| {
                    i.set_start_time(start_time)?;
                    i.enter_initialization()
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: Inst) -> c_int {
                with_instance(c, "fmi3ExitInitializationMode", |i| i.exit_initialization())
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: Inst) -> c_int {
                with_instance(c, "fmi3Terminate", |i| i.terminate())
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: Inst) -> c_int {
                with_instance(c, "fmi3Reset", |i| {
                    i.reset();
                    Ok(())
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(c: Inst, vr: *const Vr, n: usize, v: *mut f64, nv: usize) -> c_int {
                with_instance(c, "fmi3GetFloat64", |i| {
                    let out = slice_mut(v, nv, "value array")?;
                    get_values(i, slice(vr, n, "value references")?, out, Type::Real, |x| if let Value::Real(r) = x { *r } else { 0.0 })
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(c: Inst, vr: *const Vr, n: usize, v: *mut i32, nv: usize) -> c_int {
                with_instance(c, "fmi3GetInt32", |i| {
                    let out = slice_mut(v, nv, "value array")?;
                    get_values(i, slice(vr, n, "value references")?, out, Type::Integer, |x| if let Value::Integer(k) = x { *k } else { 0 })
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(c: Inst, vr: *const Vr, n: usize, v: *mut Bool, nv: usize) -> c_int {
                with_instance(c, "fmi3GetBoolean", |i| {
                    let out = slice_mut(v, nv, "value array")?;
                    get_values(i, slice(vr, n, "value references")?, out, Type::Boolean, |x| matches!(x, Value::Boolean(true)) as Bool)
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetString(c: Inst, vr: *const Vr, n: usize, v: *mut *const c_char, nv: usize) -> c_int {
                with_instance(c, "fmi3GetString", |i| {
                    let vrs = slice(vr, n, "value references")?;
                    let out = slice_mut(v, nv, "value array")?;
                    if out.len() != vrs.len() {
                        return Err(Failure { status: Status::Error, message: format!("{nv} values for {n} references") });
                    }
                    for (o, r) in out.iter_mut().zip(vrs) {
                        *o = i.get_string(*r)?;
                    }
                    Ok(())
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(c: Inst, vr: *const Vr, n: usize, v: *const f64, nv: usize) -> c_int {
                with_instance(c, "fmi3SetFloat64", |i| set_values(i, slice(vr, n, "value references")?, slice(v, nv, "values")?, |x| Value::Real(*x)))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(c: Inst, vr: *const Vr, n: usize, v: *const i32, nv: usize) -> c_int {
                with_instance(c, "fmi3SetInt32", |i| set_values(i, slice(vr, n, "value references")?, slice(v, nv, "values")?, |x| Value::Integer(*x)))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(c: Inst, vr: *const Vr, n: usize, v: *const Bool, nv: usize) -> c_int {
                with_instance(c, "fmi3SetBoolean", |i| set_values(i, slice(vr, n, "value references")?, slice(v, nv, "values")?, |x| Value::Boolean(*x != 0)))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetString(c: Inst, vr: *const Vr, n: usize, v: *const *const c_char, nv: usize) -> c_int {
                with_instance(c, "fmi3SetString", |i| {
                    let mut owned = Vec::with_capacity(nv);
                    for s in slice(v, nv, "values")? {
                        owned.push(ffi::c_str(*s).ok_or(Failure { status: Status::Error, message: "a string value is NULL".into() })?);
                    }
                    set_values(i, slice(vr, n, "value references")?, &owned, |x| Value::String(x.clone()))
                })
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(c: Inst, state: *mut *mut c_void) -> c_int {
                with_instance(c, "fmi3GetFMUState", |i| ffi::get_state(i, state))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(c: Inst, state: *mut c_void) -> c_int {
                with_instance(c, "fmi3SetFMUState", |i| ffi::set_state(i, state))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(c: Inst, state: *mut *mut c_void) -> c_int {
                with_instance(c, "fmi3FreeFMUState", |i| ffi::free_state(i, state))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(c: Inst, state: *mut c_void, size: *mut usize) -> c_int {
                with_instance(c, "fmi3SerializedFMUStateSize", |i| ffi::serialized_size(i, state, size))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(c: Inst, state: *mut c_void, bytes: *mut u8, size: usize) -> c_int {
                with_instance(c, "fmi3SerializeFMUState", |i| ffi::serialize(i, state, bytes, size))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(c: Inst, bytes: *const u8, size: usize, state: *mut *mut c_void) -> c_int {
                with_instance(c, "fmi3DeserializeFMUState", |i| ffi::deserialize(i, bytes, size, state))
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                c: Inst,
                t: f64,
                h: f64,
                _no_set_prior: Bool,
                event_handling_needed: *mut Bool,
                terminate_simulation: *mut Bool,
                early_return: *mut Bool,
                last_successful_time: *mut f64,
            ) -> c_int {
                with_instance(c, "fmi3DoStep", |i| {
                    let result = i.do_step(t, h);
                    for flag in [event_handling_needed, terminate_simulation, early_return] {
                        if let Some(f) = unsafe { flag.as_mut() } {
                            *f = 0;
                        }
                    }
                    if let Some(ls) = unsafe { last_successful_time.as_mut() } {
                        *ls = i.time();
                    }
                    result
                })
            }

            $crate::__fmi3_no_variables_of_type! {
                fmi3GetFloat32(v: *mut f32, nv: usize);
                fmi3GetInt8(v: *mut i8, nv: usize);
                fmi3GetUInt8(v: *mut u8, nv: usize);
                fmi3GetInt16(v: *mut i16, nv: usize);
                fmi3GetUInt16(v: *mut u16, nv: usize);
                fmi3GetUInt32(v: *mut u32, nv: usize);
                fmi3GetInt64(v: *mut i64, nv: usize);
                fmi3GetUInt64(v: *mut u64, nv: usize);
                fmi3GetBinary(sizes: *mut usize, v: *mut *const u8, nv: usize);
                fmi3GetClock(v: *mut Bool);
                fmi3SetFloat32(v: *const f32, nv: usize);
                fmi3SetInt8(v: *const i8, nv: usize);
                fmi3SetUInt8(v: *const u8, nv: usize);
                fmi3SetInt16(v: *const i16, nv: usize);
                fmi3SetUInt16(v: *const u16, nv: usize);
                fmi3SetUInt32(v: *const u32, nv: usize);
                fmi3SetInt64(v: *const i64, nv: usize);
                fmi3SetUInt64(v: *const u64, nv: usize);
                fmi3SetBinary(sizes: *const usize, v: *const *const u8, nv: usize);
                fmi3SetClock(v: *const Bool);
                fmi3GetIntervalDecimal(intervals: *mut f64, qualifiers: *mut c_int);
                fmi3GetIntervalFraction(counters: *mut u64, resolutions: *mut u64, qualifiers: *mut c_int);
                fmi3GetShiftDecimal(shifts: *mut f64);
                fmi3GetShiftFraction(counters: *mut u64, resolutions: *mut u64);
                fmi3SetIntervalDecimal(intervals: *const f64);
                fmi3SetIntervalFraction(counters: *const u64, resolutions: *const u64);
                fmi3SetShiftDecimal(shifts: *const f64);
                fmi3SetShiftFraction(counters: *const u64, resolutions: *const u64);
                fmi3GetOutputDerivatives(orders: *const i32, v: *mut f64, nv: usize);
            }

            $crate::__fmi3_unsupported! {
                fmi3EnterEventMode();
                fmi3EnterStepMode();
                fmi3EnterConfigurationMode();
                fmi3ExitConfigurationMode();
                fmi3EvaluateDiscreteStates();
                fmi3EnterContinuousTimeMode();
                fmi3GetNumberOfVariableDependencies(vr: Vr, n: *mut usize);
                fmi3GetVariableDependencies(dependent: Vr, a: *mut usize, b: *mut Vr, d: *mut usize, k: *mut c_int, n: usize);
                fmi3GetDirectionalDerivative(u: *const Vr, nu: usize, k: *const Vr, nk: usize, s: *const f64, ns: usize, o: *mut f64, no: usize);
                fmi3GetAdjointDerivative(u: *const Vr, nu: usize, k: *const Vr, nk: usize, s: *const f64, ns: usize, o: *mut f64, no: usize);
                fmi3UpdateDiscreteStates(a: *mut Bool, b: *mut Bool, d: *mut Bool, e: *mut Bool, f: *mut Bool, t: *mut f64);
                fmi3CompletedIntegratorStep(no_set_prior: Bool, enter_event: *mut Bool, terminate: *mut Bool);
                fmi3SetTime(t: f64);
                fmi3SetContinuousStates(x: *const f64, n: usize);
                fmi3GetContinuousStateDerivatives(x: *mut f64, n: usize);
                fmi3GetEventIndicators(x: *mut f64, n: usize);
                fmi3GetContinuousStates(x: *mut f64, n: usize);
                fmi3GetNominalsOfContinuousStates(x: *mut f64, n: usize);
                fmi3GetNumberOfEventIndicators(n: *mut usize);
                fmi3GetNumberOfContinuousStates(n: *mut usize);
                fmi3ActivateModelPartition(clock: Vr, t: f64);
            }

            const _: () = assert!(OK == 0);
        }
    };
}
