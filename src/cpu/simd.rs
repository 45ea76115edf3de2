//! Run-time choice of the vector instruction set for the CPU network's elementwise loops
//! (GraphConv's neighbour max, bias and activation, pooling, similarity): each is written once
//! as plain Rust and compiled three times by [`simd_dispatch!`] — for AVX-512, for AVX2 with
//! FMA, and for the build's baseline — and the widest the CPU has runs. The build itself stays
//! portable (no `target-cpu`); the GEMMs get the same choice from the `gemm` crate.

/// Defines `fn $name(args)` that runs its body compiled for the widest of AVX-512 and
/// AVX2 + FMA this CPU has (detected once, cached by `std`), or for the baseline.
macro_rules! simd_dispatch {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $body:block) => {
        simd_dispatch! { $(#[$meta])* $vis fn $name($($arg: $ty),*) -> () $body }
    };
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty $body:block) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[inline(always)]
            fn body($($arg: $ty),*) -> $ret $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                unsafe fn avx512($($arg: $ty),*) -> $ret {
                    body($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2($($arg: $ty),*) -> $ret {
                    body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has AVX-512F.
                    return unsafe { avx512($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the CPU has AVX2 and FMA.
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}

pub(crate) use simd_dispatch;

#[cfg(test)]
mod tests {

    simd_dispatch! {
        fn lrelu_add(y: &mut [f32], x: &[f32], slope: f32) {
            for (v, &a) in y.iter_mut().zip(x) {
                let s = *v + a;
                *v = if s < 0.0 { s * slope } else { s };
            }
        }
    }

    simd_dispatch! {
        fn row_max(x: &[f32], width: usize) -> Vec<f32> {
            let mut m = vec![f32::NEG_INFINITY; width];
            for row in x.chunks(width) {
                for (mo, &v) in m.iter_mut().zip(row) {
                    *mo = if v > *mo { v } else { *mo };
                }
            }
            m
        }
    }

    /// Whatever instruction set runs, elementwise results are those of the plain loop, bit
    /// for bit (no reassociation, no contraction), on a length that leaves a vector tail.
    #[test]
    fn dispatched_loops_equal_the_plain_ones() {
        let x: Vec<f32> = (0..1003)
            .map(|i| ((i * 37) % 101) as f32 * 0.1 - 5.0)
            .collect();
        let mut y: Vec<f32> = (0..1003)
            .map(|i| ((i * 11) % 23) as f32 * 0.3 - 3.0)
            .collect();
        let want: Vec<f32> = y
            .iter()
            .zip(&x)
            .map(|(v, a)| {
                let s = v + a;
                if s < 0.0 {
                    s * 0.2
                } else {
                    s
                }
            })
            .collect();
        lrelu_add(&mut y, &x, 0.2);
        assert_eq!(y, want);
        let m = row_max(&x[..17 * 59], 17);
        for (o, &mo) in m.iter().enumerate() {
            let want = (0..59)
                .map(|r| x[r * 17 + o])
                .fold(f32::NEG_INFINITY, f32::max);
            assert_eq!(mo, want, "column {o}");
        }
    }
}
