//! The one text form of a noise kind (`normal:0.3`, `imp:0.5@0.7`, `corr:0.3@5`, mixes with
//! `+`; the table in the module docs of [`crate::noise`]): parsing, range checks and the
//! canonical string.

use super::{NoiseSpec, Sensor, SensorKind};
use super::{CORR_LENGTH, CORR_LENGTH_RANGE, IMPULSIVE_SIGMA, MAX_SIGMA};
use std::fmt;

impl SensorKind {
    fn name(self) -> &'static str {
        match self {
            SensorKind::Normal => "corr",
            SensorKind::View => "view",
            SensorKind::Depth => "depth",
        }
    }
}

impl std::str::FromStr for NoiseSpec {
    type Err = String;

    /// Parses a spec string (see the module docs); the seed is 0.
    fn from_str(s: &str) -> Result<Self, String> {
        let mut spec = NoiseSpec {
            gaussian: 0.0,
            ..Default::default()
        };
        // The per-vertex terms' direction, once a term states it: (isotropic, along the view).
        let mut direction: Option<(bool, bool)> = None;
        let bad = |why: &str| {
            Err(format!(
                "noise '{s}': {why} (e.g. normal:0.3, iso:0.3, imp:0.5, imp:0.5@0.7, normal:0.2+imp:0.2)"
            ))
        };
        for term in s.split('+').map(str::trim) {
            let (kind, value) = term.split_once(':').unwrap_or(("normal", term));
            let (value, sigma) = match value.split_once('@') {
                Some((v, sg)) => (v, Some(sg)),
                None => (value, None),
            };
            let Ok(x) = value.trim().parse::<f32>() else {
                return bad(&format!("'{value}' is not a number"));
            };
            let sensor = match kind.trim() {
                "corr" | "correlated" => Some(SensorKind::Normal),
                "view" => Some(SensorKind::View),
                "depth" => Some(SensorKind::Depth),
                _ => None,
            };
            if let Some(kind) = sensor {
                if !(x > 0.0 && x <= MAX_SIGMA) {
                    return bad(&format!("a sensor σ must be within (0, {MAX_SIGMA}]"));
                }
                if spec.sensor.is_some() {
                    return bad("only one sensor-like term (corr, view, depth)");
                }
                let (lo, hi) = CORR_LENGTH_RANGE;
                let length = match sigma {
                    None => CORR_LENGTH,
                    Some(l) => match l.trim().parse::<f32>() {
                        Ok(v) if (lo..=hi).contains(&v) => v,
                        _ => {
                            return bad(&format!(
                                "correlation length '{l}' is not within [{lo}, {hi}]"
                            ))
                        }
                    },
                };
                spec.sensor = Some(Sensor {
                    kind,
                    sigma: x,
                    length,
                });
                continue;
            }
            let dir = match kind.trim() {
                "normal" | "gauss" | "gaussian" => (false, false),
                "iso" | "isotropic" => (true, false),
                "axis" => (false, true),
                "imp" | "impulsive" => direction.unwrap_or((false, false)),
                "iso-imp" => (true, false),
                k => return bad(&format!("unknown kind '{k}'")),
            };
            let is_gaussian = !kind.contains("imp");
            if is_gaussian {
                if !(x > 0.0 && x <= MAX_SIGMA) || sigma.is_some() {
                    return bad(&format!("a Gaussian σ must be within (0, {MAX_SIGMA}]"));
                }
                if spec.gaussian > 0.0 {
                    return bad("only one Gaussian term");
                }
                spec.gaussian = x;
            } else {
                if !(x > 0.0 && x <= 1.0) {
                    return bad("an impulsive fraction must be within (0, 1]");
                }
                if spec.impulsive > 0.0 {
                    return bad("only one impulsive term");
                }
                spec.impulsive = x;
                if let Some(sg) = sigma {
                    match sg.trim().parse::<f32>() {
                        Ok(v) if v > 0.0 && v <= MAX_SIGMA => spec.impulsive_sigma = v,
                        _ => {
                            return bad(&format!("impulse σ '{sg}' is not within (0, {MAX_SIGMA}]"))
                        }
                    }
                }
            }
            // "imp" alone takes the direction of an earlier Gaussian term; other kinds state it.
            let states = kind.trim() != "imp" && kind.trim() != "impulsive";
            match direction {
                Some(d) if states && d != dir => {
                    return bad("the Gaussian and impulsive terms must share one direction")
                }
                _ if states => direction = Some(dir),
                _ => {}
            }
        }
        (spec.isotropic, spec.along_view) = direction.unwrap_or((false, false));
        Ok(spec)
    }
}

impl fmt::Display for NoiseSpec {
    /// The canonical spec string (without the seed).
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        let dir = if self.along_view {
            "axis"
        } else if self.isotropic {
            "iso"
        } else {
            "normal"
        };
        let mut terms = Vec::new();
        if let Some(t) = &self.sensor {
            let mut term = format!("{}:{}", t.kind.name(), t.sigma);
            if t.length != CORR_LENGTH {
                term.push_str(&format!("@{}", t.length));
            }
            terms.push(term);
        }
        if self.gaussian > 0.0 {
            terms.push(format!("{dir}:{}", self.gaussian));
        }
        if self.impulsive > 0.0 {
            let kind = if self.isotropic && self.gaussian <= 0.0 {
                "iso-imp"
            } else {
                "imp"
            };
            let mut t = format!("{kind}:{}", self.impulsive);
            if self.impulsive_sigma != IMPULSIVE_SIGMA {
                t.push_str(&format!("@{}", self.impulsive_sigma));
            }
            terms.push(t);
        }
        if terms.is_empty() {
            terms.push("none".into());
        }
        write!(f, "{}", terms.join("+"))
    }
}

#[cfg(test)]
mod tests {
    use crate::noise::{add_noise, NoiseSpec};
    use crate::procedural;

    #[test]
    fn spec_strings_parse_print_and_reproduce() {
        let cases = [
            ("normal:0.3", "normal:0.3"),
            ("0.2", "normal:0.2"),
            ("iso:0.4", "iso:0.4"),
            ("imp:0.5", "imp:0.5"),
            ("imp:0.5@0.7", "imp:0.5@0.7"),
            ("iso-imp:0.3", "iso-imp:0.3"),
            ("normal:0.2+imp:0.2", "normal:0.2+imp:0.2"),
            ("iso:0.2 + imp:0.1", "iso:0.2+imp:0.1"),
            ("corr:0.3", "corr:0.3"),
            ("corr:0.3@3", "corr:0.3"),
            ("corr:0.3@5", "corr:0.3@5"),
            ("view:0.2", "view:0.2"),
            ("depth:0.3@4", "depth:0.3@4"),
            ("normal:0.1+depth:0.3", "depth:0.3+normal:0.1"),
            ("depth:0.2+imp:0.1", "depth:0.2+imp:0.1"),
            ("corr:0.2+iso:0.1+imp:0.1", "corr:0.2+iso:0.1+imp:0.1"),
            ("axis:0.3", "axis:0.3"),
            ("axis:0.2+imp:0.1", "axis:0.2+imp:0.1"),
            ("axis:0.4+view:0.5@10", "view:0.5@10+axis:0.4"),
        ];
        for (s, canonical) in cases {
            let spec: NoiseSpec = s.parse().unwrap();
            assert_eq!(spec.to_string(), canonical, "{s}");
            assert_eq!(canonical.parse::<NoiseSpec>().unwrap(), spec);
        }
        let spec: NoiseSpec = "normal:0.2+imp:0.2".parse().unwrap();
        assert_eq!(
            (spec.gaussian, spec.impulsive, spec.isotropic),
            (0.2, 0.2, false)
        );
        for bad in [
            "",
            "x:1",
            "normal:-1",
            "imp:1.5",
            "normal:9",
            "iso:0.2+iso-imp:0.1x",
            "normal:0.2+iso-imp:0.2",
            "imp:0.2@0",
            "corr:0",
            "corr:0.3@0.1",
            "corr:0.3@NaN",
            "depth:inf",
            "corr:0.2+view:0.2",
            "axis:0.2+iso-imp:0.1",
            "axis:0.2+normal:0.1",
            "axis:0.2@3",
        ] {
            assert!(bad.parse::<NoiseSpec>().is_err(), "{bad}");
        }
        let clean = procedural::sphere(2);
        let a = add_noise(
            &clean,
            &"normal:0.2+imp:0.2"
                .parse::<NoiseSpec>()
                .unwrap()
                .with_seed(9),
        );
        let b = add_noise(
            &clean,
            &"normal:0.2+imp:0.2"
                .parse::<NoiseSpec>()
                .unwrap()
                .with_seed(9),
        );
        let c = add_noise(
            &clean,
            &"normal:0.2+imp:0.2"
                .parse::<NoiseSpec>()
                .unwrap()
                .with_seed(8),
        );
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
