//! Runtime dispatch to an AVX2 build of a hot loop. The crate is compiled for baseline x86-64
//! (SSE2), which lacks 32-bit integer multiplies and float rounding instructions; the same
//! Rust loop compiled with AVX2 enabled vectorizes far better. Integer and float results are
//! identical either way (Rust never contracts `a * b + c` into an FMA), so the CPU twins keep
//! their exact semantics.

/// Defines `pub fn $name(args) -> ret` that runs `$body` compiled for AVX2 when the CPU has
/// it, and for the baseline otherwise.
macro_rules! avx2_dispatch {
    // Without a return type: the same, returning `()`.
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $body:block) => {
        $crate::simd::avx2_dispatch! {
            $(#[$meta])* $vis fn $name($($arg: $ty),*) -> () $body
        }
    };
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty $body:block) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[inline(always)]
            fn body($($arg: $ty),*) -> $ret $body

            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn with_avx2($($arg: $ty),*) -> $ret {
                    body($($arg),*)
                }
                if std::is_x86_feature_detected!("avx2") {
                    // SAFETY: the running CPU supports AVX2 (checked just above).
                    return unsafe { with_avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}

pub(crate) use avx2_dispatch;
