//! Real-time helpers: CLOCK_MONOTONIC, absolute sleeps, SCHED_FIFO,
//! mlockall, CPU affinity, and the SIGINT/SIGTERM flag.

use std::sync::atomic::{AtomicBool, Ordering};

/// CLOCK_MONOTONIC now \[ns\].
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `t_ns` (TIMER_ABSTIME, so
/// no drift accumulates); retries on EINTR.
pub fn sleep_until(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder pointer may be null
        // with TIMER_ABSTIME.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            break;
        }
    }
}

/// Sleeps until `deadline - spin_ns`, then busy-waits until `deadline`.
/// Returns the wake-up time.
pub fn wait_until(deadline: u64, spin_ns: u64) -> u64 {
    if spin_ns > 0 {
        let t = deadline.saturating_sub(spin_ns);
        if now_ns() < t {
            sleep_until(t);
        }
        loop {
            let now = now_ns();
            if now >= deadline {
                return now;
            }
            std::hint::spin_loop();
        }
    } else {
        sleep_until(deadline);
        now_ns()
    }
}

/// Real-time settings to apply to the calling thread.
#[derive(Debug, Clone, Copy)]
pub struct RtSettings {
    pub priority: i32,
    pub cpu: Option<usize>,
    pub mlock: bool,
}

/// Applies what the system permits and returns a warning for each refusal.
pub fn apply(s: &RtSettings) -> Vec<String> {
    let mut warnings = Vec::new();
    if s.mlock {
        // SAFETY: plain syscall wrapper.
        let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if r != 0 {
            warnings.push(format!(
                "mlockall failed ({}); memory is not locked",
                std::io::Error::last_os_error()
            ));
        }
    }
    if let Some(cpu) = s.cpu {
        // SAFETY: cpu_set_t is plain data; CPU_SET indexes within it (cpu is
        // validated < CPU_SETSIZE); pid 0 = the calling thread.
        let r = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if r != 0 {
            warnings.push(format!(
                "sched_setaffinity(cpu {cpu}) failed ({}); not pinned",
                std::io::Error::last_os_error()
            ));
        }
    }
    if s.priority > 0 {
        let param = libc::sched_param {
            sched_priority: s.priority,
        };
        // SAFETY: `param` is valid; pthread_self() is the calling thread.
        let r =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if r != 0 {
            warnings.push(format!(
                "SCHED_FIFO priority {} refused ({}); running with the normal scheduler",
                s.priority,
                std::io::Error::from_raw_os_error(r)
            ));
        }
    }
    // Pre-fault some stack so the first cycles do not page-fault.
    prefault_stack();
    warnings
}

#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; 128 * 1024];
    for i in (0..buf.len()).step_by(4096) {
        // SAFETY: in bounds; volatile so the writes are not optimised away.
        unsafe { std::ptr::write_volatile(&mut buf[i], 1) };
    }
    std::hint::black_box(&buf);
}

static SHUTDOWN: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: libc::c_int) {
    SHUTDOWN.store(true, Ordering::SeqCst);
}

/// Installs SIGINT/SIGTERM handlers that only set a flag.
pub fn install_signal_handlers() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler is async-signal-safe (one atomic store); the
        // sigaction struct is zero-initialised and then filled in.
        unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as *const () as libc::sighandler_t;
            libc::sigemptyset(&mut sa.sa_mask);
            sa.sa_flags = 0;
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

/// Whether SIGINT/SIGTERM arrived.
pub fn shutdown_requested() -> bool {
    SHUTDOWN.load(Ordering::Relaxed)
}
