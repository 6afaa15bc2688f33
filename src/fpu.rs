//! The floating-point mode of the threads that train and evaluate.
//!
//! Subnormal floats (magnitudes below about 1.2e-38 in f32) take a
//! microcode assist on x86 for every operation that reads or makes one,
//! about a hundred times the cost of a normal one. Training makes them: GELU
//! of a large negative pre-activation, and Adam's moments of small
//! gradients, underflow into that range, and the matrix products that read
//! them slow down as training goes on. Flush-to-zero (results) and
//! denormals-are-zero (inputs) replace them by 0, as PyTorch's
//! `torch.set_flush_denormal(True)` does; a value that small changes no
//! learned quantity that matters, but it does change the bits, so a run
//! records the mode (`rl::Hyper::flush_denormals`) and resumes with it.

/// MXCSR bits: flush to zero (15) and denormals are zero (6).
#[cfg(target_arch = "x86_64")]
const FTZ_DAZ: u32 = (1 << 15) | (1 << 6);

/// Sets this thread's mode: subnormals flushed to zero (`true`) or IEEE
/// gradual underflow (`false`). On other targets than x86-64 it does
/// nothing and returns false.
pub fn set_flush_denormals(on: bool) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr/ldmxcsr read and write this thread's SSE control
        // register; only the FTZ and DAZ bits change, which every x86-64
        // CPU supports (DAZ since SSE2 on all 64-bit parts).
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
            csr = if on { csr | FTZ_DAZ } else { csr & !FTZ_DAZ };
            std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, readonly));
        }
        true
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = on;
        false
    }
}

/// The mode for a scope: set on creation, the previous mode back on drop,
/// so the verifier and checker (exact predicates on f64) never run in it.
#[must_use = "the mode lasts as long as the guard"]
pub struct Flush {
    prev: bool,
    pool: bool,
}

impl Flush {
    /// On this thread only (a rollout step, which may run inside a pool).
    pub fn here(on: bool) -> Flush {
        let prev = flushing_denormals();
        set_flush_denormals(on);
        Flush { prev, pool: false }
    }

    /// On this thread and every thread of rayon's global pool (the tensor
    /// kernels' threads when more than one is used). Call it outside the pool.
    pub fn everywhere(on: bool) -> Flush {
        let prev = flushing_denormals();
        set_flush_denormals(on);
        rayon::broadcast(|_| {
            set_flush_denormals(on);
        });
        Flush { prev, pool: true }
    }
}

impl Drop for Flush {
    fn drop(&mut self) {
        let prev = self.prev;
        set_flush_denormals(prev);
        if self.pool {
            rayon::broadcast(|_| {
                set_flush_denormals(prev);
            });
        }
    }
}

/// Is this thread flushing subnormals (both bits set)? Read from the
/// control register itself: a float test could be moved across the mode
/// switch by the optimizer, which assumes the default mode.
pub fn flushing_denormals() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr stores this thread's SSE control register.
        unsafe { std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack)) };
        csr & FTZ_DAZ == FTZ_DAZ
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mode_flushes_subnormals_and_restores() {
        if !set_flush_denormals(true) {
            return; // not x86-64: nothing to set
        }
        assert!(flushing_denormals());
        let tiny = std::hint::black_box(1e-39f32);
        assert_eq!(std::hint::black_box(tiny * 1.0), 0.0, "DAZ reads it as 0");
        set_flush_denormals(false);
        assert!(!flushing_denormals());
        assert_eq!(std::hint::black_box(tiny * 1.0), 1e-39f32);
        // a guard restores the mode it found, here and in the pool
        {
            let _g = Flush::everywhere(true);
            assert!(flushing_denormals());
            assert!(
                rayon::broadcast(|_| flushing_denormals())
                    .iter()
                    .all(|&f| f)
            );
        }
        assert!(!flushing_denormals());
        assert!(
            rayon::broadcast(|_| flushing_denormals())
                .iter()
                .all(|&f| !f)
        );
    }
}
