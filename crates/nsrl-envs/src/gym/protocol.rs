//! The bridge's wire format: frames, opcodes, and decoding of the worker's
//! JSON space descriptions into [`Space`]s.
//!
//! A frame is a little-endian `u32` length followed by that many payload
//! bytes; the payload's first byte is the opcode. The full request/answer
//! table is in `python/nsrl_gym/worker.py`'s module docs, which is the
//! protocol's single written definition.

use serde_json::Value;

use crate::env::{Action, EnvError};
use crate::space::Space;

/// Request opcodes (nsrl -> worker).
pub(crate) mod op {
    /// Make environments.
    pub const MAKE: u8 = b'M';
    /// Reset some environments.
    pub const RESET: u8 = b'R';
    /// Step some environments.
    pub const STEP: u8 = b'S';
    /// Set a hidden parameter.
    pub const SET_ATTR: u8 = b'A';
    /// Set the physical state.
    pub const SET_STATE: u8 = b'T';
    /// Time the pure-Python loop.
    pub const BENCH: u8 = b'B';
    /// Quit.
    pub const QUIT: u8 = b'Q';
}

/// How an observation travels: one byte per element, or `f32`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ObsDtype {
    /// `uint8` elements (images).
    U8,
    /// Little-endian `f32` elements.
    F32,
}

impl ObsDtype {
    /// Bytes per element.
    pub(crate) fn width(self) -> usize {
        match self {
            ObsDtype::U8 => 1,
            ObsDtype::F32 => 4,
        }
    }
}

/// What the worker reported about the environments it made.
#[derive(Debug, Clone)]
pub(crate) struct MadeInfo {
    /// Observation space (flattened where Gymnasium's was `Dict`/`Tuple`).
    pub obs_space: Space,
    /// Action space.
    pub act_space: Space,
    /// Transport type of observations.
    pub obs_dtype: ObsDtype,
    /// Numeric attributes of the unwrapped env: (name, value, min, max).
    pub params: Vec<crate::env::HiddenParam>,
    /// Length of the settable physical state, if any.
    pub state_dim: Option<usize>,
    /// Gymnasium's registered time limit, if any.
    pub max_episode_steps: Option<u64>,
}

fn bad(msg: impl std::fmt::Display) -> EnvError {
    EnvError::Bridge(format!("malformed answer from the worker: {msg}"))
}

fn num(v: &Value) -> Result<f64, EnvError> {
    match v {
        Value::Number(n) => n.as_f64().ok_or_else(|| bad("number")),
        Value::String(s) if s == "inf" => Ok(f64::INFINITY),
        Value::String(s) if s == "-inf" => Ok(f64::NEG_INFINITY),
        other => Err(bad(format!("expected a number, got {other}"))),
    }
}

fn usizes(v: &Value) -> Result<Vec<usize>, EnvError> {
    v.as_array()
        .ok_or_else(|| bad("expected an array"))?
        .iter()
        .map(|x| x.as_u64().map(|u| u as usize).ok_or_else(|| bad("integer")))
        .collect()
}

fn bounds(v: &Value, n: usize) -> Result<Vec<f32>, EnvError> {
    if let Some(u) = v.get("uniform") {
        return Ok(vec![num(u)? as f32; n]);
    }
    let vals = v
        .get("values")
        .and_then(Value::as_array)
        .ok_or_else(|| bad("bounds"))?;
    if vals.len() != n {
        return Err(bad("bounds of the wrong length"));
    }
    vals.iter().map(|x| num(x).map(|f| f as f32)).collect()
}

/// Decodes a space description (`{"kind": ...}`) sent by the worker.
pub(crate) fn space_from_json(v: &Value) -> Result<Space, EnvError> {
    let kind = v
        .get("kind")
        .and_then(Value::as_str)
        .ok_or_else(|| bad("space kind"))?;
    match kind {
        "discrete" => Ok(Space::Discrete {
            n: v.get("n").and_then(Value::as_u64).ok_or_else(|| bad("n"))?,
            start: v.get("start").and_then(Value::as_i64).unwrap_or(0),
        }),
        "multi_discrete" => Ok(Space::MultiDiscrete {
            nvec: usizes(v.get("nvec").ok_or_else(|| bad("nvec"))?)?
                .into_iter()
                .map(|n| n as u64)
                .collect(),
        }),
        "box" => {
            let shape = usizes(v.get("shape").ok_or_else(|| bad("shape"))?)?;
            let n = shape.iter().product::<usize>().max(1);
            Ok(Space::Box {
                low: bounds(v.get("low").ok_or_else(|| bad("low"))?, n)?,
                high: bounds(v.get("high").ok_or_else(|| bad("high"))?, n)?,
                shape,
            })
        }
        other => Err(bad(format!("unknown space kind '{other}'"))),
    }
}

/// Decodes the worker's answer to `MAKE`.
pub(crate) fn made_from_json(v: &Value) -> Result<MadeInfo, EnvError> {
    let obs_dtype = match v.get("obs_dtype").and_then(Value::as_str) {
        Some("u8") => ObsDtype::U8,
        Some("f32") => ObsDtype::F32,
        other => return Err(bad(format!("obs_dtype {other:?}"))),
    };
    let mut params = Vec::new();
    for p in v
        .get("params")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
    {
        let bound = |k: &str, dflt: f64| match p.get(k) {
            None | Some(Value::Null) => Ok(dflt),
            Some(x) => num(x),
        };
        params.push(crate::env::HiddenParam {
            name: p
                .get("name")
                .and_then(Value::as_str)
                .ok_or_else(|| bad("param name"))?
                .to_string(),
            value: num(p.get("value").ok_or_else(|| bad("param value"))?)?,
            min: bound("min", f64::NEG_INFINITY)?,
            max: bound("max", f64::INFINITY)?,
        });
    }
    Ok(MadeInfo {
        obs_space: space_from_json(v.get("obs").ok_or_else(|| bad("obs"))?)?,
        act_space: space_from_json(v.get("act").ok_or_else(|| bad("act"))?)?,
        obs_dtype,
        params,
        state_dim: v
            .get("state_dim")
            .and_then(Value::as_u64)
            .map(|d| d as usize),
        max_episode_steps: v.get("max_episode_steps").and_then(Value::as_u64),
    })
}

/// Appends an action's raw bytes (`i64` per discrete element, `f32` per box
/// element), as the worker's `STEP` expects.
pub(crate) fn put_action(buf: &mut Vec<u8>, a: &Action) {
    match a {
        Action::Discrete(i) => buf.extend_from_slice(&i.to_le_bytes()),
        Action::Continuous(v) => {
            for x in v {
                buf.extend_from_slice(&x.to_le_bytes());
            }
        }
        Action::MultiDiscrete(v) => {
            for x in v {
                buf.extend_from_slice(&(*x as i64).to_le_bytes());
            }
        }
    }
}

/// A cursor over an answer's bytes; every read checks the length.
pub(crate) struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// Starts reading at `pos`.
    pub(crate) fn new(buf: &'a [u8], pos: usize) -> Self {
        Reader { buf, pos }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], EnvError> {
        if self.pos + n > self.buf.len() {
            return Err(bad(format!(
                "answer too short ({} bytes, needed {})",
                self.buf.len(),
                self.pos + n
            )));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    /// Reads a `u8`.
    pub(crate) fn u8(&mut self) -> Result<u8, EnvError> {
        Ok(self.take(1)?[0])
    }

    /// Reads an `f64`.
    pub(crate) fn f64(&mut self) -> Result<f64, EnvError> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }

    /// Reads `n` observation elements into `out` (cleared first).
    pub(crate) fn obs(
        &mut self,
        dtype: ObsDtype,
        n: usize,
        out: &mut Vec<f32>,
    ) -> Result<(), EnvError> {
        let bytes = self.take(n * dtype.width())?;
        out.clear();
        match dtype {
            ObsDtype::U8 => out.extend(bytes.iter().map(|&b| b as f32)),
            ObsDtype::F32 => out.extend(
                bytes
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))),
            ),
        }
        Ok(())
    }

    /// Reads the numeric `info` extras: `u16 n` + n x (`u8 len`, name, `f64`).
    pub(crate) fn extras(&mut self) -> Result<Vec<(String, f64)>, EnvError> {
        let n = u16::from_le_bytes(self.take(2)?.try_into().expect("2 bytes"));
        let mut out = Vec::with_capacity(n as usize);
        for _ in 0..n {
            let len = self.u8()? as usize;
            let name = String::from_utf8_lossy(self.take(len)?).into_owned();
            out.push((name, self.f64()?));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_spaces_and_infinite_bounds() {
        let v: Value = serde_json::from_str(
            r#"{"kind":"box","shape":[2],"low":{"values":[-1.5,"-inf"]},"high":{"uniform":"inf"}}"#,
        )
        .unwrap();
        let s = space_from_json(&v).unwrap();
        assert_eq!(
            s,
            Space::Box {
                low: vec![-1.5, f32::NEG_INFINITY],
                high: vec![f32::INFINITY; 2],
                shape: vec![2]
            }
        );
        let d: Value = serde_json::from_str(r#"{"kind":"discrete","n":3,"start":-1}"#).unwrap();
        assert_eq!(
            space_from_json(&d).unwrap(),
            Space::Discrete { n: 3, start: -1 }
        );
        let bad_kind: Value = serde_json::from_str(r#"{"kind":"text"}"#).unwrap();
        assert!(space_from_json(&bad_kind).is_err());
    }

    #[test]
    fn reader_rejects_short_answers() {
        let bytes = [1u8, 2, 3];
        let mut r = Reader::new(&bytes, 0);
        assert_eq!(r.u8().unwrap(), 1);
        assert!(r.f64().is_err());
    }

    #[test]
    fn actions_encode_little_endian() {
        let mut b = Vec::new();
        put_action(&mut b, &Action::Discrete(1));
        put_action(&mut b, &Action::Continuous(vec![0.5]));
        assert_eq!(&b[..8], &1i64.to_le_bytes());
        assert_eq!(&b[8..], &0.5f32.to_le_bytes());
    }
}
