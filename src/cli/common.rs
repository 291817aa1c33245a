//! Arguments shared by every command: backend choice and small parsers.

use birdseye::calib::files::HomographyFile;
use birdseye::pipeline::{Backend, BackendChoice};
use birdseye::{Error, Result};

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BackendFlag {
    /// A real GPU when one exists, else the CPU twins (also when the only adapter is a
    /// software rasterizer such as lavapipe, where the twins are faster).
    #[default]
    Auto,
    /// A GPU adapter, software ones included.
    Gpu,
    Cpu,
}

#[derive(clap::Args, Debug, Clone)]
pub struct BackendArg {
    /// Where the pixel stages run.
    #[arg(long, value_enum, default_value_t = BackendFlag::Auto, env = "BIRDSEYE_BACKEND")]
    pub backend: BackendFlag,
    /// GPU adapter to use: `gpu`, `cpu` (a software one such as lavapipe) or part of its name.
    #[arg(long, env = "BIRDSEYE_ADAPTER")]
    pub adapter: Option<String>,
}

impl BackendArg {
    /// The backend the flags ask for; the library's note (e.g. falling back to the CPU) is
    /// printed in one line.
    pub fn backend(&self) -> Result<Backend> {
        let choice = match self.backend {
            BackendFlag::Auto => BackendChoice::Auto,
            BackendFlag::Gpu => BackendChoice::Gpu,
            BackendFlag::Cpu => BackendChoice::Cpu,
        };
        let (backend, note) = Backend::choose(choice, self.adapter.as_deref())?;
        if let Some(note) = note {
            eprintln!("{note}");
        }
        Ok(backend)
    }
}

/// A value parser for a finite number in `lo..=hi`: clap's error names the flag, this the
/// range (`invalid value '1e12' for '--imu-hz <IMU_HZ>': 1e12 is outside 0 < x <= 10000`).
pub fn number_in(
    lo: f64,
    hi: f64,
) -> impl Fn(&str) -> std::result::Result<f64, String> + Clone + Send + Sync + 'static {
    move |s| {
        let v = parse_number(s)?;
        if (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(format!("{v} is outside {lo} <= x <= {hi}"))
        }
    }
}

/// A value parser for a finite number in `0 < x <= hi` (rates, lengths, focal lengths).
pub fn positive_up_to(
    hi: f64,
) -> impl Fn(&str) -> std::result::Result<f64, String> + Clone + Send + Sync + 'static {
    move |s| {
        let v = parse_number(s)?;
        if v > 0.0 && v <= hi {
            Ok(v)
        } else {
            Err(format!("{v} is outside 0 < x <= {hi}"))
        }
    }
}

fn parse_number(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{:?} is not a number", s.trim()))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{v} is not a finite number"))
    }
}

/// A library error about a field of the file at `path` (`Error::InvalidParameter` naming the
/// field) as an error naming the file too; other errors unchanged.
pub fn in_file(path: &std::path::Path) -> impl FnOnce(Error) -> Error + '_ {
    move |e| match e {
        Error::InvalidParameter { name, reason } => Error::file(path, name, reason),
        other => other,
    }
}

/// Parses `x,y`.
pub fn parse_point(s: &str) -> std::result::Result<[f64; 2], String> {
    let s = s.trim();
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 2 {
        return Err(format!("expected x,y, got {s:?}"));
    }
    let x: f64 = parts[0]
        .trim()
        .parse()
        .map_err(|_| format!("bad number in {s:?}"))?;
    let y: f64 = parts[1]
        .trim()
        .parse()
        .map_err(|_| format!("bad number in {s:?}"))?;
    if !x.is_finite() || !y.is_finite() {
        return Err(format!("non-finite coordinate in {s:?}"));
    }
    Ok([x, y])
}

/// Parses `N` comma-separated finite numbers.
pub fn parse_numbers<const N: usize>(s: &str) -> std::result::Result<[f64; N], String> {
    let s = s.trim();
    let v: Vec<f64> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .map_err(|_| format!("bad number in {s:?}"))
        })
        .collect::<std::result::Result<_, _>>()?;
    let values: [f64; N] = v.try_into().map_err(|_| {
        let count = ["one", "two", "three", "four"]
            .get(N.wrapping_sub(1))
            .map_or_else(|| N.to_string(), |w| w.to_string());
        format!("expected {count} comma-separated numbers, got {s:?}")
    })?;
    if values.iter().any(|x| !x.is_finite()) {
        return Err(format!("non-finite value in {s:?}"));
    }
    Ok(values)
}

/// Parses four comma-separated finite numbers.
pub fn parse_quad(s: &str) -> std::result::Result<[f64; 4], String> {
    parse_numbers::<4>(s)
}

/// Parses `WxH`.
pub fn parse_size(s: &str) -> std::result::Result<[u32; 2], String> {
    let s = s.trim();
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WxH, got {s:?}"))?;
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("bad width in {s:?}"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("bad height in {s:?}"))?;
    Ok([w, h])
}

/// `--homography H.json` or `--src` / `--dst` four point pairs.
#[derive(clap::Args, Debug, Clone)]
pub struct HomographyArg {
    /// JSON file {"H": [[...],[...],[...]]}: source pixel to output pixel, row-major.
    #[arg(long, conflicts_with_all = ["src", "dst"])]
    pub homography: Option<std::path::PathBuf>,
    /// Four source points x,y (with --dst: the exact four-point homography). Negative
    /// coordinates in the plain form: `--src -5,3 ...`.
    #[arg(long, num_args = 4, value_parser = parse_point, requires = "dst")]
    pub src: Option<Vec<[f64; 2]>>,
    /// Four destination points x,y.
    #[arg(long, num_args = 4, value_parser = parse_point, requires = "src")]
    pub dst: Option<Vec<[f64; 2]>>,
}

impl HomographyArg {
    pub fn is_given(&self) -> bool {
        self.homography.is_some() || self.src.is_some()
    }

    /// The homography the arguments name, if they name one.
    pub fn given(&self) -> Result<Option<[[f64; 3]; 3]>> {
        if self.is_given() {
            self.resolve().map(Some)
        } else {
            Ok(None)
        }
    }

    /// The homography the arguments name.
    pub fn resolve(&self) -> Result<[[f64; 3]; 3]> {
        match (&self.homography, &self.src, &self.dst) {
            (Some(path), _, _) => Ok(HomographyFile::load(path)?.h),
            (None, Some(s), Some(d)) => {
                let s: &[[f64; 2]; 4] = s
                    .as_slice()
                    .try_into()
                    .map_err(|_| Error::param("--src", "needs exactly four points"))?;
                let d: &[[f64; 2]; 4] = d
                    .as_slice()
                    .try_into()
                    .map_err(|_| Error::param("--dst", "needs exactly four points"))?;
                Ok(birdseye::calib::homography::four_point(s, d)?)
            }
            _ => Err(Error::param(
                "homography",
                "give --homography H.json or --src x,y x,y x,y x,y --dst x,y x,y x,y x,y",
            )),
        }
    }
}
