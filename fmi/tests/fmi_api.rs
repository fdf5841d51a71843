//! The FMI C API called the way a careless master might: wrong states, unknown value
//! references, NaN, NULL pointers, double terminate, in random order, on several
//! instances at once. Nothing may crash the host, every call returns a defined
//! status, and a fresh instance still works afterwards.

use std::ffi::{c_char, c_int, c_void};
use std::ptr::{null, null_mut};

use qlmpvic_control::rng::Rng;
use qlmpvic_fmi::controller::Controller;
use qlmpvic_fmi::Model;

// The controller FMU's C functions, compiled into this test as into the FMU's binary.
qlmpvic_fmi::export_fmi2!(qlmpvic_fmi::controller::Controller);
qlmpvic_fmi::export_fmi3!(qlmpvic_fmi::controller::Controller);
use fmi2::*;
use fmi3::*;

fn token() -> String {
    Controller::token()
}

const X: u32 = 1;
const CONTROL_PERIOD: u32 = 100;
const SETPOINT: u32 = 10;
const TRAIN_EVERY: u32 = 115;
const LEARNING: u32 = 120;
const WEIGHTS: u32 = 122;

fn cstr(s: &str) -> std::ffi::CString {
    std::ffi::CString::new(s).unwrap()
}

unsafe fn new2(name: &str) -> *mut c_void {
    let tok = cstr(&token());
    fmi2Instantiate(cstr(name).as_ptr(), 1, tok.as_ptr(), null(), null(), 0, 0)
}

unsafe fn new3(name: &str) -> *mut c_void {
    let tok = cstr(&token());
    fmi3InstantiateCoSimulation(cstr(name).as_ptr(), tok.as_ptr(), null(), 0, 0, 0, 0, null(), 0, null_mut(), None, null_mut())
}

/// No weights file and rare training events keep thousands of calls quick.
unsafe fn configure(c: *mut c_void, v3: bool) {
    let empty = cstr("");
    let s = [empty.as_ptr()];
    let rare = [1000i32];
    if v3 {
        fmi3SetString(c, &WEIGHTS, 1, s.as_ptr(), 1);
        fmi3SetInt32(c, &TRAIN_EVERY, 1, rare.as_ptr(), 1);
    } else {
        fmi2SetString(c, &WEIGHTS, 1, s.as_ptr());
        fmi2SetInteger(c, &TRAIN_EVERY, 1, rare.as_ptr());
    }
}

#[test]
fn thousands_of_random_calls_never_crash_and_a_fresh_instance_still_works() {
    let mut rng = Rng::new(2024);
    let mut insts: Vec<(*mut c_void, bool, f64)> = Vec::new();
    for k in 0..3 {
        let v3 = k % 2 == 1;
        let c = unsafe {
            if v3 {
                new3("fuzz")
            } else {
                new2("fuzz")
            }
        };
        assert!(!c.is_null());
        unsafe { configure(c, v3) };
        insts.push((c, v3, 0.0));
    }
    let vrs = [0u32, 1, 2, 3, 4, 10, 11, 16, 100, 101, 111, 120, 121, 122, 999, u32::MAX];
    let reals = [0.5, -1.0, f64::NAN, f64::INFINITY, 1e300, 0.0, 0.31, 25.0];
    let mut statuses = [0usize; 5];
    let mut states: Vec<(usize, *mut c_void)> = Vec::new();
    for _ in 0..3000 {
        let i = rng.below(insts.len());
        let (c, v3, t) = insts[i];
        // Now and then the NULL instance.
        let c = if rng.below(40) == 0 { null_mut() } else { c };
        let vr = vrs[rng.below(vrs.len())];
        let val = reals[rng.below(reals.len())];
        let null_arrays = rng.below(15) == 0;
        let vrp: *const u32 = if null_arrays { null() } else { &vr };
        let mut out = [0.0f64; 1];
        let mut iout = [0i32; 1];
        let op = rng.below(16);
        let s: c_int = unsafe {
            match (op, v3) {
                (0, false) => fmi2SetReal(c, vrp, 1, &val),
                (0, true) => fmi3SetFloat64(c, vrp, 1, &val, 1),
                (1, false) => fmi2GetReal(c, vrp, 1, if null_arrays { null_mut() } else { out.as_mut_ptr() }),
                (1, true) => fmi3GetFloat64(c, vrp, 1, out.as_mut_ptr(), 1),
                (2, false) => fmi2GetInteger(c, vrp, 1, iout.as_mut_ptr()),
                (2, true) => fmi3GetInt32(c, vrp, 1, iout.as_mut_ptr(), 1),
                (3, false) => fmi2EnterInitializationMode(c),
                (3, true) => fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0),
                (4, false) => fmi2ExitInitializationMode(c),
                (4, true) => fmi3ExitInitializationMode(c),
                (5 | 6 | 7, _) => {
                    let h = [0.1, 1.0 / 6.0, 0.7, -0.1, 0.0, f64::NAN][rng.below(6)];
                    let start = if rng.below(5) == 0 { t + 1.0 } else { t };
                    let s = if v3 {
                        let (mut a, mut b, mut e, mut last) = (0u8, 0u8, 0u8, 0.0);
                        fmi3DoStep(c, start, h, 1, &mut a, &mut b, &mut e, &mut last)
                    } else {
                        fmi2DoStep(c, start, h, 1)
                    };
                    if s == 0 {
                        insts[i].2 = start + h;
                    }
                    s
                }
                (8, false) => fmi2Terminate(c),
                (8, true) => fmi3Terminate(c),
                (9, false) => {
                    insts[i].2 = 0.0;
                    let s = fmi2Reset(c);
                    configure(c, false);
                    s
                }
                (9, true) => {
                    insts[i].2 = 0.0;
                    let s = fmi3Reset(c);
                    configure(c, true);
                    s
                }
                (10, _) => {
                    let mut st: *mut c_void = null_mut();
                    let s = if v3 { fmi3GetFMUState(c, &mut st) } else { fmi2GetFMUstate(c, &mut st) };
                    if s == 0 {
                        states.push((i, st));
                    }
                    s
                }
                (11, _) => {
                    // A state of this instance, another instance's, or a bogus pointer.
                    let st = match states.get(rng.below(states.len() + 1)) {
                        Some(&(_, p)) => p,
                        None => 0x1234usize as *mut c_void,
                    };
                    if v3 {
                        fmi3SetFMUState(c, st)
                    } else {
                        fmi2SetFMUstate(c, st)
                    }
                }
                (12, _) if !states.is_empty() => {
                    let k = rng.below(states.len());
                    let (owner, mut st) = states[k];
                    let s = if v3 { fmi3FreeFMUState(c, &mut st) } else { fmi2FreeFMUstate(c, &mut st) };
                    if s == 0 && c == insts[owner].0 {
                        states.swap_remove(k);
                    }
                    s
                }
                (13, false) => fmi2SetBoolean(c, &LEARNING, 1, &(rng.below(2) as c_int)),
                (13, true) => fmi3SetBoolean(c, &LEARNING, 1, &(rng.below(2) as u8), 1),
                (14, false) => {
                    let mut p: *const c_char = null();
                    fmi2GetString(c, vrp, 1, &mut p)
                }
                (14, true) => fmi3GetFloat32(c, vrp, 1, null_mut(), 1),
                (_, false) => fmi2GetDirectionalDerivative(c, null(), 0, null(), 0, null(), null_mut()),
                (_, true) => fmi3UpdateDiscreteStates(c, null_mut(), null_mut(), null_mut(), null_mut(), null_mut(), null_mut()),
            }
        };
        assert!((0..=3).contains(&s), "op {op} returned {s}");
        statuses[s as usize] += 1;
        if op == 1 && s == 0 && vr == SETPOINT {
            assert!(out[0].is_finite() && (0.3..=0.7).contains(&out[0]), "setpoint {}", out[0]);
        }
    }
    // Plenty of both outcomes: the sequence exercised the refusals and real work.
    assert!(statuses[0] > 300 && statuses[3] > 300, "{statuses:?}");
    for (c, v3, _) in insts {
        unsafe {
            if v3 {
                fmi3FreeInstance(c)
            } else {
                fmi2FreeInstance(c)
            }
        };
    }
    // A fresh instance works after all that.
    unsafe {
        let c = new2("after");
        configure(c, false);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi2ExitInitializationMode(c), 0);
        let z = [0.45f64, 0.0, 10.0];
        assert_eq!(fmi2SetReal(c, [1u32, 2, 3].as_ptr(), 3, z.as_ptr()), 0);
        assert_eq!(fmi2DoStep(c, 0.0, 1.0, 1), 0);
        let mut sp = 0.0;
        assert_eq!(fmi2GetReal(c, &SETPOINT, 1, &mut sp), 0);
        assert!((0.3..=0.7).contains(&sp), "{sp}");
        let mut steps = 0;
        assert_eq!(fmi2GetInteger(c, &18, 1, &mut steps), 0);
        assert_eq!(steps, 6, "one 1 s step at 6 Hz acts six times");
        assert_eq!(fmi2Terminate(c), 0);
        assert_eq!(fmi2Terminate(c), 3, "terminating twice is an error");
        fmi2FreeInstance(c);
    }
}

#[test]
fn refusals_name_the_problem_and_leave_values_unchanged() {
    unsafe {
        let c = new3("strict");
        assert!(!c.is_null());
        let nan = f64::NAN;
        assert_eq!(fmi3SetFloat64(c, &X, 1, &nan, 1), 0, "a NaN measurement is the controller's to reject");
        assert_eq!(fmi3SetFloat64(c, &X, 1, &0.5, 1), 0);
        assert_eq!(fmi3SetFloat64(c, &CONTROL_PERIOD, 1, &nan, 1), 3, "a NaN parameter is refused");
        assert_eq!(fmi3SetFloat64(c, &SETPOINT, 1, &0.5, 1), 3, "outputs cannot be set");
        assert_eq!(fmi3SetFloat64(c, &999, 1, &0.5, 1), 3, "unknown reference");
        assert_eq!(fmi3SetFloat64(c, &X, 1, null(), 1), 3, "NULL values");
        assert_eq!(fmi3DoStep(c, 0.0, 0.1, 1, null_mut(), null_mut(), null_mut(), null_mut()), 3, "doStep before init");
        // All or nothing: a batch with one bad value sets none.
        let (vrs, vals) = ([1u32, CONTROL_PERIOD], [0.42f64, f64::NAN]);
        assert_eq!(fmi3SetFloat64(c, vrs.as_ptr(), 2, vals.as_ptr(), 2), 3);
        configure(c, true);
        assert_eq!(fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0), 0);
        let mut x = 0.0;
        assert_eq!(fmi3GetFloat64(c, &X, 1, &mut x, 1), 0);
        assert_eq!(x, 0.5, "the refused batch left x at its start value");
        assert_eq!(fmi3ExitInitializationMode(c), 0);
        assert_eq!(fmi3DoStep(c, 0.0, 1e9, 1, null_mut(), null_mut(), null_mut(), null_mut()), 3, "a step of 1e9 s is refused, not run");
        assert_eq!(fmi3DoStep(c, 0.0, 0.5, 1, null_mut(), null_mut(), null_mut(), null_mut()), 0, "and the instance steps on");
        // A wrong token or kind is refused at instantiation.
        let bad = cstr("{nope}");
        assert!(fmi3InstantiateCoSimulation(cstr("x").as_ptr(), bad.as_ptr(), null(), 0, 0, 0, 0, null(), 0, null_mut(), None, null_mut()).is_null());
        assert!(fmi2Instantiate(cstr("x").as_ptr(), 0, cstr(&token()).as_ptr(), null(), null(), 0, 0).is_null());
        fmi3FreeInstance(c);
    }
}

/// The FMI 3 API alone, every function of it, with what an FMI 3 master can get wrong
/// beyond FMI 2: array lengths that do not match the references, every scalar type
/// (most of which this FMU has no variable of), serialized states that are truncated,
/// bit-flipped or random, the unsupported modes, log categories. Every call returns a
/// defined status, the outputs stay finite and in bounds, and a state serialized from
/// one instance and deserialized into a fresh one continues the same.
#[test]
fn thousands_of_random_fmi3_calls_never_crash() {
    let mut rng = Rng::new(33);
    let mut insts: Vec<(*mut c_void, f64)> = (0..3)
        .map(|_| unsafe {
            let c = new3("fuzz3");
            assert!(!c.is_null());
            configure(c, true);
            (c, 0.0)
        })
        .collect();
    unsafe {
        let tok = cstr(&token());
        assert!(fmi3InstantiateModelExchange(cstr("me").as_ptr(), tok.as_ptr(), null(), 0, 0, null_mut(), None).is_null(), "no model exchange");
    }
    let vrs = [0u32, 1, 2, 3, 10, 11, 12, 16, 17, 18, 100, 105, 111, 115, 120, 121, 122, 999, u32::MAX];
    let reals = [0.45, -1.0, f64::NAN, f64::NEG_INFINITY, 1e300, 0.0, 5e-324, 12.0];
    let strings = [cstr(""), cstr("/nonexistent/w.safetensors"), cstr("qlmpvic.weights"), cstr("\u{00e9}\u{1F916}")];
    let mut serialized: Vec<Vec<u8>> = Vec::new();
    let mut states: Vec<(usize, *mut c_void)> = Vec::new();
    let mut statuses = [0usize; 5];
    for _ in 0..4000 {
        let i = rng.below(insts.len());
        let (c, t) = insts[i];
        let c = if rng.below(50) == 0 { null_mut() } else { c };
        // Up to 4 references, any of them, and a values count that may not match.
        let n = rng.below(5);
        let vr: Vec<u32> = (0..8).map(|_| vrs[rng.below(vrs.len())]).collect();
        let nv = if rng.below(4) == 0 { rng.below(5) } else { n };
        let vrp = if rng.below(20) == 0 { null() } else { vr.as_ptr() };
        let vals: Vec<f64> = (0..8).map(|_| reals[rng.below(reals.len())]).collect();
        let mut out = [0.0f64; 8];
        let mut iout = [0i32; 8];
        let mut bout = [0u8; 8];
        let mut sout = [null::<c_char>(); 8];
        let op = rng.below(24);
        let s: c_int = unsafe {
            match op {
                0 => fmi3SetFloat64(c, vrp, n, vals.as_ptr(), nv),
                1 => fmi3GetFloat64(c, vrp, n, if rng.below(10) == 0 { null_mut() } else { out.as_mut_ptr() }, nv),
                2 => fmi3SetInt32(c, vrp, n, [1i32, 0, -5, i32::MAX, 7, 1000, 3, 2].as_ptr(), nv),
                3 => fmi3GetInt32(c, vrp, n, iout.as_mut_ptr(), nv),
                4 => fmi3SetBoolean(c, vrp, n, [1u8, 0, 2, 255, 1, 0, 1, 0].as_ptr(), nv),
                5 => fmi3GetBoolean(c, vrp, n, bout.as_mut_ptr(), nv),
                6 => {
                    let p: Vec<*const c_char> = (0..8).map(|_| if rng.below(6) == 0 { null() } else { strings[rng.below(strings.len())].as_ptr() }).collect();
                    fmi3SetString(c, vrp, n, p.as_ptr(), nv)
                }
                7 => fmi3GetString(c, vrp, n, sout.as_mut_ptr(), nv),
                // Types this FMU has no variable of.
                8 => match rng.below(6) {
                    0 => fmi3GetFloat32(c, vrp, n, [0f32; 8].as_mut_ptr(), nv),
                    1 => fmi3SetInt64(c, vrp, n, [1i64; 8].as_ptr(), nv),
                    2 => fmi3GetUInt8(c, vrp, n, [0u8; 8].as_mut_ptr(), nv),
                    3 => fmi3SetBinary(c, vrp, n, [1usize; 8].as_ptr(), [b"x".as_ptr(); 8].as_ptr(), nv),
                    4 => fmi3GetClock(c, vrp, n, bout.as_mut_ptr()),
                    _ => fmi3GetIntervalDecimal(c, vrp, n, out.as_mut_ptr(), iout.as_mut_ptr()),
                },
                9 => fmi3EnterInitializationMode(c, rng.below(2) as u8, 1e-6, 0.0, rng.below(2) as u8, 10.0),
                10 => fmi3ExitInitializationMode(c),
                11..=14 => {
                    let h = [0.1, 1.0 / 6.0, 0.7, -0.1, 0.0, f64::NAN, 3.0][rng.below(7)];
                    let start = if rng.below(5) == 0 { t + 0.5 } else { t };
                    let (mut a, mut b, mut e, mut last) = (9u8, 9u8, 9u8, f64::NAN);
                    let s = fmi3DoStep(c, start, h, 1, &mut a, &mut b, &mut e, &mut last);
                    if s == 0 {
                        insts[i].1 = start + h;
                        assert!(a == 0 && b == 0 && e == 0 && (last - (start + h)).abs() < 1e-9, "doStep's flags {a} {b} {e} {last}");
                    }
                    s
                }
                15 => fmi3Terminate(c),
                16 => {
                    insts[i].1 = 0.0;
                    let s = fmi3Reset(c);
                    configure(c, true);
                    s
                }
                17 => {
                    let mut st = null_mut();
                    let s = fmi3GetFMUState(c, &mut st);
                    if s == 0 {
                        states.push((i, st));
                    }
                    s
                }
                18 => {
                    let st = states.get(rng.below(states.len() + 1)).map_or(0x1234usize as *mut c_void, |s| s.1);
                    fmi3SetFMUState(c, st)
                }
                19 if !states.is_empty() => {
                    // Serialize one of this instance's states into a buffer that may be short.
                    let k = rng.below(states.len());
                    let mut size = 0usize;
                    let s = fmi3SerializedFMUStateSize(c, states[k].1, &mut size);
                    if s != 0 {
                        s
                    } else {
                        let len = if rng.below(4) == 0 { size / 2 } else { size };
                        let mut bytes = vec![0u8; len];
                        let s = fmi3SerializeFMUState(c, states[k].1, bytes.as_mut_ptr(), len);
                        if s == 0 {
                            assert_eq!(len, size, "a short buffer was accepted");
                            serialized.push(bytes);
                        }
                        s
                    }
                }
                20 => {
                    // Deserialize a whole, truncated, bit-flipped or random byte string.
                    let mut bytes =
                        serialized.get(rng.below(serialized.len() + 1)).cloned().unwrap_or_else(|| (0..rng.below(300)).map(|_| rng.below(256) as u8).collect());
                    match rng.below(4) {
                        0 => bytes.truncate(rng.below(bytes.len() + 1)),
                        1 if !bytes.is_empty() => {
                            let b = rng.below(bytes.len());
                            bytes[b] ^= 1 << rng.below(8);
                        }
                        _ => {}
                    }
                    let mut st = null_mut();
                    let s = fmi3DeserializeFMUState(c, bytes.as_ptr(), bytes.len(), &mut st);
                    if s == 0 {
                        states.push((i, st));
                    }
                    s
                }
                21 if !states.is_empty() => {
                    let k = rng.below(states.len());
                    let (owner, mut st) = states[k];
                    let s = fmi3FreeFMUState(c, &mut st);
                    if s == 0 && c == insts[owner].0 {
                        states.swap_remove(k);
                    }
                    s
                }
                22 => {
                    let cats = [cstr("logEvents"), cstr("logStatusError"), cstr("logNope")];
                    let p: Vec<*const c_char> = (0..3).map(|k| cats[k].as_ptr()).collect();
                    fmi3SetDebugLogging(c, rng.below(2) as u8, rng.below(4), p.as_ptr())
                }
                _ => match rng.below(5) {
                    0 => fmi3EnterEventMode(c),
                    1 => fmi3EnterStepMode(c),
                    2 => fmi3EnterConfigurationMode(c),
                    3 => fmi3SetTime(c, 1.0),
                    _ => fmi3GetNumberOfContinuousStates(c, &mut 0usize),
                },
            }
        };
        assert!((0..=3).contains(&s), "op {op} returned {s}");
        statuses[s as usize] += 1;
        if s == 0 && (op == 1 || op == 3) {
            for (k, &r) in vr[..n].iter().enumerate() {
                if op == 1 && r == SETPOINT {
                    assert!((0.3..=0.7).contains(&out[k]), "setpoint {}", out[k]);
                }
                if op == 1 && r == SETPOINT + 1 {
                    assert!((0.1..=5.0).contains(&out[k]), "damping ratio {}", out[k]);
                }
                if op == 1 {
                    assert!(!out[k].is_nan() || r <= 3, "output {r} is NaN");
                }
            }
        }
    }
    eprintln!("statuses (ok, warning, discard, error, fatal): {statuses:?}; {} states serialized", serialized.len());
    assert!(statuses[0] > 400 && statuses[3] > 400, "{statuses:?}");
    assert!(!serialized.is_empty(), "no state was serialized: the test reached too little");
    for (c, _) in insts.drain(..) {
        unsafe { fmi3FreeInstance(c) };
    }
    // A state serialized from one instance continues the same in a fresh one.
    unsafe {
        let steps = |c: *mut c_void, k0: usize, k1: usize| -> Vec<f64> {
            let mut out = Vec::new();
            for k in k0..k1 {
                let t = k as f64 / 6.0;
                let z = [0.45 + 0.05 * (t * 0.7).sin(), 0.05 * (t * 0.7).cos(), 6.0 * (t * 0.3).sin()];
                assert_eq!(fmi3SetFloat64(c, [1u32, 2, 3].as_ptr(), 3, z.as_ptr(), 3), 0);
                assert_eq!(fmi3DoStep(c, t, 1.0 / 6.0, 1, null_mut(), null_mut(), null_mut(), null_mut()), 0);
                let mut u = [0.0; 2];
                assert_eq!(fmi3GetFloat64(c, [SETPOINT, SETPOINT + 1].as_ptr(), 2, u.as_mut_ptr(), 2), 0);
                out.extend(u);
            }
            out
        };
        let start = |c: *mut c_void| {
            configure(c, true);
            fmi3SetInt32(c, &TRAIN_EVERY, 1, &5, 1);
            assert_eq!(fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0), 0);
            assert_eq!(fmi3ExitInitializationMode(c), 0);
        };
        let a = new3("a");
        start(a);
        steps(a, 0, 400);
        let mut st = null_mut();
        assert_eq!(fmi3GetFMUState(a, &mut st), 0);
        let mut size = 0;
        assert_eq!(fmi3SerializedFMUStateSize(a, st, &mut size), 0);
        let mut bytes = vec![0u8; size];
        assert_eq!(fmi3SerializeFMUState(a, st, bytes.as_mut_ptr(), size), 0);
        let expected = steps(a, 400, 500);
        let b = new3("b");
        start(b);
        let mut st_b = null_mut();
        assert_eq!(fmi3DeserializeFMUState(b, bytes.as_ptr(), size, &mut st_b), 0);
        assert_eq!(fmi3SetFMUState(b, st_b), 0);
        assert!(steps(b, 400, 500) == expected, "the fresh instance did not continue the same");
        let mut trains = 0;
        assert_eq!(fmi3GetInt32(b, &16, 1, &mut trains, 1), 0);
        assert!(trains > 20, "only {trains} training events: the state carried little learning");
        fmi3FreeFMUState(a, &mut st);
        fmi3FreeFMUState(b, &mut st_b);
        fmi3FreeInstance(a);
        fmi3FreeInstance(b);
    }
}
