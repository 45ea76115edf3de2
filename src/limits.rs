//! The range of every numeric option, in one place: the command line parses its flags with
//! these (so a bad value is refused before any work starts) and the library's option types
//! check themselves against the same ranges.
//!
//! Ceilings on counts sit far above any real use (the defaults are 1–20) yet low enough that
//! a typo cannot start a run of days.

/// A whole-number option and its inclusive range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Count {
    /// The flag's name, as the user types it.
    pub name: &'static str,
    /// Smallest value.
    pub min: usize,
    /// Largest value.
    pub max: usize,
}

/// A real-valued option: finite, within `(min, max]` when `open_min`, else `[min, max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Real {
    /// The flag's name, as the user types it.
    pub name: &'static str,
    /// Lower bound.
    pub min: f64,
    /// Whether the lower bound itself is refused.
    pub open_min: bool,
    /// Upper bound (inclusive).
    pub max: f64,
}

impl Count {
    /// `v` when it is within the range, else the one-line reason.
    pub fn check(&self, v: usize) -> Result<usize, String> {
        if (self.min..=self.max).contains(&v) {
            Ok(v)
        } else {
            Err(self.reason(&v.to_string()))
        }
    }

    /// Parses a flag's text; the error says what is allowed (the caller names the flag).
    pub fn parse(&self, s: &str) -> Result<usize, String> {
        match s.trim().parse::<usize>() {
            Ok(v) if (self.min..=self.max).contains(&v) => Ok(v),
            _ => Err(self.allowed()),
        }
    }

    /// What the option takes, in words.
    pub fn allowed(&self) -> String {
        format!("a whole number from {} to {}", self.min, self.max)
    }

    fn reason(&self, got: &str) -> String {
        format!("{} {got}: {}", self.name, self.allowed())
    }
}

impl Real {
    /// `v` when it is finite and within the range, else the one-line reason.
    pub fn check(&self, v: f64) -> Result<f64, String> {
        let above = if self.open_min {
            v > self.min
        } else {
            v >= self.min
        };
        if v.is_finite() && above && v <= self.max {
            Ok(v)
        } else {
            Err(self.reason(&v.to_string()))
        }
    }

    /// Parses a flag's text; the error says what is allowed (the caller names the flag).
    pub fn parse(&self, s: &str) -> Result<f64, String> {
        match s.trim().parse::<f64>() {
            Ok(v) if self.check(v).is_ok() => Ok(v),
            _ => Err(self.allowed()),
        }
    }

    /// [`Self::parse`] as an `f32`.
    pub fn parse_f32(&self, s: &str) -> Result<f32, String> {
        self.parse(s).map(|v| v as f32)
    }

    /// What the option takes, in words.
    pub fn allowed(&self) -> String {
        let lo = if self.open_min { "above" } else { "from" };
        format!("a finite number {lo} {} up to {}", self.min, self.max)
    }

    fn reason(&self, got: &str) -> String {
        format!("{} {got}: {}", self.name, self.allowed())
    }
}

/// FCL passes (`--passes`).
pub const PASSES: Count = Count {
    name: "--passes",
    min: 1,
    max: 64,
};
/// Vertex update iterations per pass (`--vertex-iters`).
pub const VERTEX_ITERS: Count = Count {
    name: "--vertex-iters",
    min: 0,
    max: 10_000,
};
/// Tangential share of each vertex iteration (`--tangential`); above 0.5 (the relaxation
/// round's share) the update starts to shrink meshes.
pub const TANGENTIAL: Real = Real {
    name: "--tangential",
    min: 0.0,
    open_min: false,
    max: 0.5,
};
/// Tangential relaxation rounds per pass (`--relax`).
pub const RELAX: Count = Count {
    name: "--relax",
    min: 0,
    max: 100,
};
/// Taubin pre-smoothing steps of a denoise (library only).
pub const PRESMOOTH: Count = Count {
    name: "presmooth",
    min: 0,
    max: 10_000,
};
/// Patches per network chunk (library only).
pub const CHUNK: Count = Count {
    name: "chunk",
    min: 1,
    max: 1 << 24,
};
/// BNF normal filtering iterations (`--normal-iters`).
pub const NORMAL_ITERS: Count = Count {
    name: "--normal-iters",
    min: 1,
    max: 10_000,
};
/// Taubin steps (`--steps`).
pub const STEPS: Count = Count {
    name: "--steps",
    min: 1,
    max: 10_000,
};
/// Taubin λ (`--lambda`).
pub const LAMBDA: Real = Real {
    name: "--lambda",
    min: 0.0,
    open_min: true,
    max: 1.0,
};
/// Taubin μ (`--mu`): below −λ, checked with λ.
pub const MU: Real = Real {
    name: "--mu",
    min: -1.0,
    open_min: false,
    max: 0.0,
};
/// Training epochs of one stage (`--epochs`).
pub const EPOCHS: Count = Count {
    name: "--epochs",
    min: 0,
    max: 100_000,
};
/// Patches per training batch (`--batch`).
pub const BATCH: Count = Count {
    name: "--batch",
    min: 1,
    max: 65_536,
};
/// Centre faces sampled per noisy mesh per epoch (`--samples`).
pub const SAMPLES: Count = Count {
    name: "--samples",
    min: 1,
    max: 10_000_000,
};
/// Warm-up steps (`--warmup`).
pub const WARMUP: Count = Count {
    name: "--warmup",
    min: 0,
    max: 10_000_000,
};
/// Epochs within a stage at which the rate halves (`--halve-at`).
pub const HALVE_AT: Count = Count {
    name: "--halve-at",
    min: 1,
    max: 100_000,
};
/// The largest held-out mesh validated on (`--val-max-faces`).
pub const VAL_MAX_FACES: Count = Count {
    name: "--val-max-faces",
    min: 0,
    max: 100_000_000,
};
/// Learning rate (`--lr`).
pub const LR: Real = Real {
    name: "--lr",
    min: 0.0,
    open_min: true,
    max: 1.0,
};
/// Wall-clock budget of one training call in minutes (`--time-limit`): up to a year.
pub const TIME_LIMIT: Real = Real {
    name: "--time-limit",
    min: 0.0,
    open_min: true,
    max: 525_600.0,
};
/// A fraction of the vertices hit by impulses (`--impulsive`).
pub const IMPULSIVE: Real = Real {
    name: "--impulsive",
    min: 0.0,
    open_min: true,
    max: 1.0,
};
/// `fcl-gpu noise --gaussian` (0: none).
pub const GAUSSIAN: Real = Real {
    name: "--gaussian",
    min: 0.0,
    open_min: false,
    max: crate::noise::MAX_SIGMA as f64,
};
/// `fcl-gpu noise --impulsive` (0: none).
pub const NOISE_IMPULSIVE: Real = Real {
    name: "--impulsive",
    min: 0.0,
    open_min: false,
    max: 1.0,
};
/// A picture's width and height in pixels (`render --size`).
pub const PICTURE_SIZE: Count = Count {
    name: "--size",
    min: 16,
    max: 8192,
};
/// The top of an error colour scale in degrees (`render --max-deg`).
pub const MAX_DEG: Real = Real {
    name: "--max-deg",
    min: 0.0,
    open_min: true,
    max: 180.0,
};
/// A device's fp32 peak in GFLOP/s (`gpu-report --peak-gflops`).
pub const PEAK_GFLOPS: Real = Real {
    name: "--peak-gflops",
    min: 0.0,
    open_min: true,
    max: 1e7,
};
/// A view's azimuth in degrees (`render --view AZ,EL`).
pub const AZIMUTH: Real = Real {
    name: "azimuth",
    min: -360.0,
    open_min: false,
    max: 360.0,
};
/// A view's elevation in degrees (`render --view AZ,EL`): short of the poles, where the
/// camera's up direction is undefined.
pub const ELEVATION: Real = Real {
    name: "elevation",
    min: -89.9,
    open_min: false,
    max: 89.9,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_reals_refuse_what_is_out_of_range() {
        assert_eq!(PASSES.parse("4"), Ok(4));
        for bad in ["0", "65", "1e12", "-1", "", "x", "18446744073709551616"] {
            assert_eq!(PASSES.parse(bad), Err("a whole number from 1 to 64".into()));
        }
        assert_eq!(
            PASSES.check(100),
            Err("--passes 100: a whole number from 1 to 64".into())
        );
        assert_eq!(VERTEX_ITERS.parse("0"), Ok(0));
        assert_eq!(LR.parse("0.001"), Ok(0.001));
        for bad in ["NaN", "inf", "-inf", "1e30", "0", "-0.1", "1e309"] {
            assert!(LR.parse(bad).is_err(), "{bad}");
        }
        assert_eq!(GAUSSIAN.parse("0"), Ok(0.0));
        assert!(IMPULSIVE.parse("0").is_err());
        assert!(IMPULSIVE.parse("2").is_err());
        assert!(PEAK_GFLOPS.parse("-1").is_err());
    }
}
