//! Parsers for the flag values shared by several subcommands: borders, sizes, pairs, image sizes.
//!
//! These only turn text into values. Whether a value is *valid* for a kernel (an even ksize, a zero block size,
//! a negative sigma...) is the library's decision: the CLI passes it through and reports the library's error.

use peregrine::Border;

/// Parses `reflect101|reflect|replicate|constant[:v]` (also `reflect_101`, `reflect-101`, `default`).
pub fn parse_border(s: &str) -> Result<Border, String> {
    let lower = s.trim().to_ascii_lowercase();
    let (name, value) = match lower.split_once(':') {
        Some((n, v)) => (n, Some(v)),
        None => (lower.as_str(), None),
    };
    let border = match name {
        "reflect101" | "reflect_101" | "reflect-101" | "default" => Border::Reflect101,
        "reflect" => Border::Reflect,
        "replicate" => Border::Replicate,
        "constant" => {
            let v = match value {
                Some(v) => v
                    .parse::<f64>()
                    .map_err(|_| format!("constant border value '{v}' is not a number"))?,
                None => 0.0,
            };
            return Ok(Border::Constant(v));
        }
        _ => {
            return Err(format!(
                "unknown border '{s}' (use reflect101, reflect, replicate or constant[:v])"
            ));
        }
    };
    if value.is_some() {
        return Err(format!(
            "border '{name}' takes no value (only constant:v does)"
        ));
    }
    Ok(border)
}

/// Parses `N` or `W,H` (also `WxH`) into a pair of values; `N` means `(N, N)`.
fn parse_pair<T: std::str::FromStr + Copy>(s: &str) -> Result<(T, T), String> {
    let s = s.trim();
    let parts: Vec<&str> = s.split([',', 'x', 'X']).map(str::trim).collect();
    let one = |p: &str| {
        p.parse::<T>()
            .map_err(|_| format!("'{p}' is not a valid number in '{s}'"))
    };
    match parts.as_slice() {
        [a] => {
            let a = one(a)?;
            Ok((a, a))
        }
        [a, b] => Ok((one(a)?, one(b)?)),
        _ => Err(format!("'{s}' is not N or W,H")),
    }
}

/// Parses a kernel size `N` or `W,H` (unsigned).
pub fn parse_usize_pair(s: &str) -> Result<(usize, usize), String> {
    parse_pair::<usize>(s)
}

/// Parses a signed pair `N` or `W,H` (e.g. the zero zone `-1,-1`). Only `,` separates signed values.
pub fn parse_i32_pair(s: &str) -> Result<(i32, i32), String> {
    let s = s.trim();
    let one = |p: &str| {
        p.trim()
            .parse::<i32>()
            .map_err(|_| format!("'{p}' is not a valid integer in '{s}'"))
    };
    match s.split_once(',') {
        None => {
            let a = one(s)?;
            Ok((a, a))
        }
        Some((a, b)) => Ok((one(a)?, one(b)?)),
    }
}

/// Parses an image size `WxH` (both at least 1).
pub fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let (w, h) = s
        .trim()
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("size '{s}' is not WIDTHxHEIGHT (e.g. 640x480)"))?;
    let w: usize = w
        .trim()
        .parse()
        .map_err(|_| format!("size '{s}': width '{w}' is not a number"))?;
    let h: usize = h
        .trim()
        .parse()
        .map_err(|_| format!("size '{s}': height '{h}' is not a number"))?;
    if w == 0 || h == 0 {
        return Err(format!("size '{s}' must be at least 1x1"));
    }
    Ok((w, h))
}

/// Parses a comma-separated list with `item`.
pub fn parse_list<T>(s: &str, item: impl Fn(&str) -> Result<T, String>) -> Result<Vec<T>, String> {
    let v: Vec<T> = s
        .split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(item)
        .collect::<Result<_, _>>()?;
    if v.is_empty() {
        return Err(format!("'{s}' is an empty list"));
    }
    Ok(v)
}

/// Parses a list of sizes `640x480,1920x1080`.
pub fn parse_sizes(s: &str) -> Result<Vec<(usize, usize)>, String> {
    parse_list(s, parse_size)
}

/// Parses a list of thread counts `1,2` (each at least 1).
pub fn parse_threads(s: &str) -> Result<Vec<usize>, String> {
    parse_list(s, |p| match p.parse::<usize>() {
        Ok(0) | Err(_) => Err(format!(
            "thread count '{p}' must be a whole number of at least 1"
        )),
        Ok(n) => Ok(n),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn borders() {
        assert_eq!(parse_border("reflect101"), Ok(Border::Reflect101));
        assert_eq!(parse_border("Reflect_101"), Ok(Border::Reflect101));
        assert_eq!(parse_border("reflect"), Ok(Border::Reflect));
        assert_eq!(parse_border("replicate"), Ok(Border::Replicate));
        assert_eq!(parse_border("constant"), Ok(Border::Constant(0.0)));
        assert_eq!(parse_border("constant:-7.5"), Ok(Border::Constant(-7.5)));
        assert!(parse_border("constant:x").is_err());
        assert!(parse_border("wrap").is_err());
        assert!(parse_border("reflect:3").is_err());
    }

    #[test]
    fn pairs_and_sizes() {
        assert_eq!(parse_usize_pair("5"), Ok((5, 5)));
        assert_eq!(parse_usize_pair("3,7"), Ok((3, 7)));
        assert_eq!(parse_usize_pair("3x7"), Ok((3, 7)));
        assert!(parse_usize_pair("-3").is_err());
        assert!(parse_usize_pair("1,2,3").is_err());
        assert_eq!(parse_i32_pair("-1"), Ok((-1, -1)));
        assert_eq!(parse_i32_pair("-1,2"), Ok((-1, 2)));
        assert_eq!(
            parse_sizes("640x480, 1920x1080"),
            Ok(vec![(640, 480), (1920, 1080)])
        );
        assert!(parse_sizes("0x480").is_err());
        assert!(parse_sizes("640").is_err());
        assert_eq!(parse_threads("1,2"), Ok(vec![1, 2]));
        assert!(parse_threads("0").is_err());
        assert!(parse_threads("").is_err());
    }
}
