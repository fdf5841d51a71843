//! The training worker below the control thread, as a robot's controller runs its loop
//! above its learning: with `QlmpcConfig::train_nice` > 0 a training event raises its own
//! thread's nice value (Linux; the threads it spawns inherit it), so a control thread
//! woken at its period preempts it. Off by default: at the robot's pace `act` did not
//! need it, and in the demo a starved worker lands late and stalls frames
//! (docs/decisions.md). The numbers do not depend on it: a training event lands at its
//! fixed period whatever the timing.

/// Raises the calling thread's nice value by `by` (at most to 19); no-op for 0, where
/// the OS has no per-thread nice value, or where it refuses.
pub fn lower_this_thread(by: u32) {
    #[cfg(target_os = "linux")]
    if by > 0 {
        // SAFETY: getpriority/setpriority with PRIO_PROCESS and who = 0 read and set the
        // calling thread's nice value (Linux keeps it per thread); no memory is passed.
        unsafe {
            let now = libc::getpriority(libc::PRIO_PROCESS, 0);
            libc::setpriority(libc::PRIO_PROCESS, 0, (now + by.min(19) as i32).min(19));
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = by;
}

/// The calling thread's nice value (0 where the OS has none).
pub fn this_thread_nice() -> i32 {
    #[cfg(target_os = "linux")]
    // SAFETY: as above; getpriority only reads.
    unsafe {
        libc::getpriority(libc::PRIO_PROCESS, 0)
    }
    #[cfg(not(target_os = "linux"))]
    0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lowered_thread_runs_below_its_spawner_and_its_children_inherit_it() {
        let base = this_thread_nice();
        let (mine, child) = std::thread::spawn(|| {
            lower_this_thread(10);
            let child = std::thread::scope(|s| s.spawn(this_thread_nice).join().expect("child"));
            (this_thread_nice(), child)
        })
        .join()
        .expect("worker");
        if cfg!(target_os = "linux") {
            assert_eq!(mine, (base + 10).min(19));
            assert_eq!(child, mine);
            assert_eq!(this_thread_nice(), base, "the spawner keeps its priority");
        }
        let same = std::thread::spawn(|| {
            lower_this_thread(0);
            this_thread_nice()
        })
        .join()
        .expect("worker");
        assert_eq!(same, base, "0 leaves the priority");
    }
}
