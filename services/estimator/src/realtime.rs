//! Real-time habits of the time-critical process: memory locked and pre-faulted, a real-time
//! scheduling priority and CPU affinity where the system allows them. Each is asked for by the
//! service's options; a refusal by the system (no privilege, no such CPU) is a clear warning,
//! not a failure: the estimator still works, only with worse tails.

/// What to ask the system for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Realtime {
    /// Lock all current and future pages into RAM (mlockall) and pre-fault the stack.
    pub lock_memory: bool,
    /// SCHED_FIFO priority (1–99), if any.
    pub fifo_priority: Option<i32>,
    /// The CPU to pin the process to, if any.
    pub cpu: Option<usize>,
}

/// What the system granted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Granted {
    /// Memory locked.
    pub memory_locked: bool,
    /// Real-time priority set.
    pub fifo: bool,
    /// Affinity set.
    pub pinned: bool,
    /// One line per refusal.
    pub warnings: Vec<String>,
}

fn os_error(what: &str) -> String {
    format!("{what}: {}", std::io::Error::last_os_error())
}

/// Applies `rt` to the calling process and logs a warning for each part the system refused
/// (the service runs on: that is the deployment's to fix).
pub fn apply(rt: &Realtime) -> Granted {
    let granted = try_apply(rt);
    for w in &granted.warnings {
        tracing::warn!("real-time: {w}");
    }
    granted
}

fn try_apply(rt: &Realtime) -> Granted {
    let mut g = Granted::default();
    if rt.lock_memory {
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            g.memory_locked = true;
            prefault_stack();
        } else {
            g.warnings
                .push(os_error("mlockall (memory stays pageable)"));
        }
    }
    if let Some(priority) = rt.fifo_priority {
        let param = libc::sched_param {
            sched_priority: priority.clamp(1, 99),
        };
        // SAFETY: pid 0 is the calling process; `param` is a valid sched_param.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            g.fifo = true;
        } else {
            g.warnings
                .push(os_error("SCHED_FIFO (normal scheduling kept)"));
        }
    }
    if let Some(cpu) = rt.cpu {
        // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes inside it.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = core::mem::zeroed();
            if cpu < 8 * core::mem::size_of::<libc::cpu_set_t>() {
                libc::CPU_SET(cpu, &mut set);
            }
            libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            g.pinned = true;
        } else {
            g.warnings
                .push(os_error(&format!("CPU affinity {cpu} (not pinned)")));
        }
    }
    g
}

/// Touches 256 KiB of stack so that the first deep call of the filter does not page-fault.
fn prefault_stack() {
    let mut buf = [0u8; 256 * 1024];
    for i in (0..buf.len()).step_by(4096) {
        // SAFETY: in-bounds volatile write to a local buffer, to keep it from being optimised out.
        unsafe { core::ptr::write_volatile(&mut buf[i], 1) };
    }
    core::hint::black_box(&buf);
}
