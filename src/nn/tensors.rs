//! Named `f32` tensors to and from safetensors bytes (the project's checkpoint format).

use std::collections::HashMap;

use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

use super::NnError;

/// A named tensor: name, shape, row-major values.
pub type Named = (String, Vec<usize>, Vec<f32>);

/// Tensors by name, as [`deserialize`] returns them: shape and values.
pub type TensorMap = HashMap<String, (Vec<usize>, Vec<f32>)>;

/// Serialises `tensors` (all `f32`) with optional string metadata.
pub fn serialize(
    tensors: &[Named],
    metadata: Option<HashMap<String, String>>,
) -> Result<Vec<u8>, NnError> {
    let bytes: Vec<Vec<u8>> = tensors
        .iter()
        .map(|(_, _, v)| v.iter().flat_map(|x| x.to_le_bytes()).collect())
        .collect();
    let mut views = Vec::with_capacity(tensors.len());
    for ((name, shape, _), b) in tensors.iter().zip(&bytes) {
        let view = TensorView::new(Dtype::F32, shape.clone(), b).map_err(|e| NnError::Tensor {
            name: name.clone(),
            message: e.to_string(),
        })?;
        views.push((name.as_str(), view));
    }
    safetensors::tensor::serialize(views, metadata).map_err(|e| NnError::Tensor {
        name: "(file)".into(),
        message: e.to_string(),
    })
}

/// Reads every tensor of a safetensors buffer as `f32` (stored `f32`, `f64`, `f16` or `bf16`).
pub fn deserialize(bytes: &[u8]) -> Result<TensorMap, NnError> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| NnError::Tensor {
        name: "(file)".into(),
        message: format!("not a valid safetensors buffer: {e}"),
    })?;
    let mut out = HashMap::new();
    for (name, view) in st.tensors() {
        let d = view.data();
        let values: Vec<f32> = match view.dtype() {
            Dtype::F32 => d
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
            Dtype::F64 => d
                .chunks_exact(8)
                .map(|c| {
                    let mut w = [0u8; 8];
                    w.copy_from_slice(c);
                    f64::from_le_bytes(w) as f32
                })
                .collect(),
            Dtype::BF16 => d
                .chunks_exact(2)
                .map(|c| f32::from_bits(u32::from(u16::from_le_bytes([c[0], c[1]])) << 16))
                .collect(),
            other => {
                return Err(NnError::Tensor {
                    name,
                    message: format!("has dtype {other:?}; f32, f64 or bf16 expected"),
                });
            }
        };
        out.insert(name, (view.shape().to_vec(), values));
    }
    Ok(out)
}

/// The string metadata of a safetensors buffer, if any.
pub fn metadata(bytes: &[u8]) -> Result<Option<HashMap<String, String>>, NnError> {
    let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| NnError::Tensor {
        name: "(file)".into(),
        message: format!("not a safetensors file: {e}"),
    })?;
    Ok(meta.metadata().clone())
}

/// Takes tensor `name` out of `map`, checking its shape.
pub fn take(map: &mut TensorMap, name: &str, shape: &[usize]) -> Result<Vec<f32>, NnError> {
    let (s, v) = map.remove(name).ok_or_else(|| NnError::Tensor {
        name: name.into(),
        message: "missing".into(),
    })?;
    if s != shape {
        return Err(NnError::Tensor {
            name: name.into(),
            message: format!("has shape {s:?}, expected {shape:?}"),
        });
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_shape_checks() {
        let t = vec![
            ("a".to_string(), vec![2, 2], vec![1.0, 2.0, 3.0, 4.0]),
            ("b".to_string(), vec![1], vec![-0.5]),
        ];
        let meta = HashMap::from([("k".to_string(), "v".to_string())]);
        let bytes = serialize(&t, Some(meta.clone())).unwrap();
        assert_eq!(metadata(&bytes).unwrap(), Some(meta));
        let mut m = deserialize(&bytes).unwrap();
        assert!(take(&mut m, "a", &[4]).is_err());
        let mut m = deserialize(&bytes).unwrap();
        assert_eq!(
            take(&mut m, "a", &[2, 2]).unwrap(),
            vec![1.0, 2.0, 3.0, 4.0]
        );
        assert!(take(&mut m, "c", &[1]).is_err());
        assert!(deserialize(&bytes[..bytes.len() - 3]).is_err());
        let bad = vec![("x".to_string(), vec![3], vec![1.0])];
        assert!(serialize(&bad, None).is_err());
    }
}
