//! The policy file (`policies/*.onnx`): export of a [`PolicyNet`] as an ONNX model, its
//! metadata, and parsing back exactly the graph this exporter writes.
//!
//! The graph (ir_version 10, opset 17, float32, `raw_data` little-endian initializers):
//!
//! ```text
//! obs [batch, n_obs]
//!  → Sub(obs_mean) → Div(obs_std) → Clip(−10, 10)                 obs_std = sqrt(var + 1e-8)
//!  → Gemm(hidden0_weight, hidden0_bias, transB=1) → Tanh → …      one pair per hidden layer
//!  → Gemm(output_weight, output_bias, transB=1) → Clip(−1, 1)     the canonical action
//!  → Mul(action_half_range) → Add(action_mid)
//!  → action [batch, 4]                                            throttle, elevator, rudder, aileron
//! ```
//!
//! `metadata_props`: `observation_layout` (JSON `{"layout": NAME, "fields": [{"name", "unit"}…]}`),
//! `action_layout` (JSON `[{"name", "unit", "low", "high"}…]`), `algorithm`, `scenarios`,
//! `seed`, `git_revision`, `shearguard_version`, and the rest of [`PolicyNet::metadata`].

use super::policy::{
    Dense, N_ACTIONS, OBS_CLIP, OBS_VAR_EPS, PolicyError, PolicyNet, RESERVED_METADATA,
};
use onnx_protobuf::{
    AttributeProto, GraphProto, Message, ModelProto, NodeProto, OperatorSetIdProto,
    StringStringEntryProto, TensorProto, TensorShapeProto, TypeProto, ValueInfoProto,
    attribute_proto::AttributeType, tensor_proto::DataType, tensor_shape_proto::Dimension,
    tensor_shape_proto::dimension, type_proto,
};
use serde::{Deserialize, Serialize};
use shearguard_core::fsutil::write_atomic;
use std::collections::BTreeMap;
use std::path::Path;

/// The ONNX IR version written.
pub const IR_VERSION: i64 = 10;
/// The default-domain opset written.
pub const OPSET: i64 = 17;
/// Graph input name.
pub const INPUT: &str = "obs";
/// Graph output name.
pub const OUTPUT: &str = "action";
/// The symbolic batch dimension.
pub const BATCH_DIM: &str = "batch";
/// `producer_name`.
pub const PRODUCER: &str = "shearguard";

/// `observation_layout` metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationLayoutMeta {
    /// Layout name (`paper`, `instruments`).
    pub layout: String,
    /// The channels, in order.
    pub fields: Vec<FieldMeta>,
}

/// One observation channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldMeta {
    /// Name.
    pub name: String,
    /// Unit.
    pub unit: String,
}

/// One action channel of `action_layout`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionFieldMeta {
    /// Name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Physical value at canonical −1.
    pub low: f32,
    /// Physical value at canonical +1.
    pub high: f32,
}

fn format_err(reason: impl Into<String>) -> PolicyError {
    PolicyError::Format {
        reason: reason.into(),
    }
}

/// The `observation_layout` metadata of `net`.
pub fn observation_layout_meta(net: &PolicyNet) -> ObservationLayoutMeta {
    ObservationLayoutMeta {
        layout: net.layout.clone(),
        fields: net
            .obs_names
            .iter()
            .zip(&net.obs_units)
            .map(|(n, u)| FieldMeta {
                name: n.clone(),
                unit: u.clone(),
            })
            .collect(),
    }
}

/// The `action_layout` metadata of `net`.
pub fn action_layout_meta(net: &PolicyNet) -> Vec<ActionFieldMeta> {
    // An unreadable `action_space` is reported by the check that reads this layout back.
    net.action_space()
        .unwrap_or_default()
        .fields()
        .iter()
        .enumerate()
        .map(|(i, f)| ActionFieldMeta {
            name: f.name.into(),
            unit: f.unit.into(),
            low: net.action_low[i],
            high: net.action_high[i],
        })
        .collect()
}

/// Parse the `observation_layout` entry of a metadata map.
///
/// # Errors
/// [`PolicyError::Format`] if it is missing or malformed.
pub fn parse_observation_layout(
    meta: &BTreeMap<String, String>,
) -> Result<ObservationLayoutMeta, PolicyError> {
    let s = meta
        .get("observation_layout")
        .ok_or_else(|| format_err("metadata has no `observation_layout`"))?;
    serde_json::from_str(s).map_err(|e| format_err(format!("metadata `observation_layout`: {e}")))
}

/// Parse the `action_layout` entry of a metadata map.
///
/// # Errors
/// [`PolicyError::Format`] if it is missing or malformed.
pub fn parse_action_layout(
    meta: &BTreeMap<String, String>,
) -> Result<Vec<ActionFieldMeta>, PolicyError> {
    let s = meta
        .get("action_layout")
        .ok_or_else(|| format_err("metadata has no `action_layout`"))?;
    serde_json::from_str(s).map_err(|e| format_err(format!("metadata `action_layout`: {e}")))
}

/// The metadata written into the file: the generated layouts, this build's version and git
/// revision (unless `net.metadata` carries older ones, e.g. a re-export), then `net.metadata`.
fn file_metadata(net: &PolicyNet) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert(
        "shearguard_version".to_string(),
        env!("CARGO_PKG_VERSION").to_string(),
    );
    m.insert(
        "git_revision".to_string(),
        shearguard_core::host::GIT_REVISION.to_string(),
    );
    for (k, v) in &net.metadata {
        m.insert(k.clone(), v.clone());
    }
    m.insert(
        "observation_layout".into(),
        serde_json::to_string(&observation_layout_meta(net)).expect("layout serialises"),
    );
    m.insert(
        "action_layout".into(),
        serde_json::to_string(&action_layout_meta(net)).expect("layout serialises"),
    );
    m
}

fn tensor(name: &str, dims: &[usize], data: &[f32]) -> TensorProto {
    debug_assert_eq!(dims.iter().product::<usize>(), data.len());
    let mut t = TensorProto::new();
    t.name = name.into();
    t.dims = dims.iter().map(|&d| d as i64).collect();
    t.data_type = DataType::FLOAT as i32;
    t.raw_data = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    t
}

fn node(op: &str, name: &str, inputs: &[&str], output: &str) -> NodeProto {
    let mut n = NodeProto::new();
    n.op_type = op.into();
    n.name = name.into();
    n.input = inputs.iter().map(|s| s.to_string()).collect();
    n.output = vec![output.into()];
    n
}

fn int_attr(name: &str, v: i64) -> AttributeProto {
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::INT.into();
    a.i = v;
    a
}

fn value_info(name: &str, width: usize) -> ValueInfoProto {
    let dim = |v: dimension::Value| {
        let mut d = Dimension::new();
        d.value = Some(v);
        d
    };
    let mut shape = TensorShapeProto::new();
    shape.dim = vec![
        dim(dimension::Value::DimParam(BATCH_DIM.into())),
        dim(dimension::Value::DimValue(width as i64)),
    ];
    let mut tt = type_proto::Tensor::new();
    tt.elem_type = DataType::FLOAT as i32;
    tt.shape = Some(shape).into();
    let mut ty = TypeProto::new();
    ty.value = Some(type_proto::Value::TensorType(tt));
    let mut v = ValueInfoProto::new();
    v.name = name.into();
    v.type_ = Some(ty).into();
    v
}

/// The policy as an ONNX model.
///
/// # Errors
/// [`PolicyError::Invalid`] if [`PolicyNet::validate`] fails.
pub fn to_model(net: &PolicyNet) -> Result<ModelProto, PolicyError> {
    net.validate()?;
    let n = net.n_obs();
    let mut g = GraphProto::new();
    g.name = "shearguard_policy".into();
    g.doc_string = format!(
        "Deterministic windshear escape policy: obs [batch, {n}] SI ({} layout) -> action \
         [batch, 4] = throttle (1), elevator, rudder, aileron (rad), clipped to the actuator \
         limits. Normalisation clip((obs - mean) / sqrt(var + 1e-8), -10, 10) is in the graph.",
        net.layout
    );
    g.input = vec![value_info(INPUT, n)];
    g.output = vec![value_info(OUTPUT, N_ACTIONS)];
    let init = &mut g.initializer;
    init.push(tensor("obs_mean", &[n], &net.obs_mean));
    init.push(tensor("obs_std", &[n], &net.obs_std()));
    init.push(tensor("obs_clip_min", &[], &[-OBS_CLIP]));
    init.push(tensor("obs_clip_max", &[], &[OBS_CLIP]));
    let nodes = &mut g.node;
    nodes.push(node(
        "Sub",
        "normalize_sub",
        &[INPUT, "obs_mean"],
        "obs_centered",
    ));
    nodes.push(node(
        "Div",
        "normalize_div",
        &["obs_centered", "obs_std"],
        "obs_scaled",
    ));
    nodes.push(node(
        "Clip",
        "normalize_clip",
        &["obs_scaled", "obs_clip_min", "obs_clip_max"],
        "obs_normalized",
    ));
    let gemm = |prefix: &str, x: &str, d: &Dense, out: &str| {
        let w = format!("{prefix}_weight");
        let b = format!("{prefix}_bias");
        let mut nd = node("Gemm", &format!("{prefix}_gemm"), &[x, &w, &b], out);
        nd.attribute.push(int_attr("transB", 1));
        (
            nd,
            tensor(&w, &[d.n_out, d.n_in], &d.weight),
            tensor(&b, &[d.n_out], &d.bias),
        )
    };
    let mut x = "obs_normalized".to_string();
    for (k, d) in net.hidden.iter().enumerate() {
        let pre = format!("hidden{k}_pre");
        let out = format!("hidden{k}");
        let (nd, w, b) = gemm(&format!("hidden{k}"), &x, d, &pre);
        nodes.push(nd);
        init.push(w);
        init.push(b);
        nodes.push(node("Tanh", &format!("hidden{k}_tanh"), &[&pre], &out));
        x = out;
    }
    let (nd, w, b) = gemm("output", &x, &net.output, "action_raw");
    nodes.push(nd);
    init.push(w);
    init.push(b);
    init.push(tensor("action_clip_min", &[], &[-1.0]));
    init.push(tensor("action_clip_max", &[], &[1.0]));
    init.push(tensor(
        "action_half_range",
        &[N_ACTIONS],
        &net.action_half_range(),
    ));
    init.push(tensor("action_mid", &[N_ACTIONS], &net.action_mid()));
    nodes.push(node(
        "Clip",
        "action_clip",
        &["action_raw", "action_clip_min", "action_clip_max"],
        "action_canonical",
    ));
    nodes.push(node(
        "Mul",
        "action_scale",
        &["action_canonical", "action_half_range"],
        "action_scaled",
    ));
    nodes.push(node(
        "Add",
        "action_offset",
        &["action_scaled", "action_mid"],
        OUTPUT,
    ));

    let mut m = ModelProto::new();
    m.ir_version = IR_VERSION;
    let mut op = OperatorSetIdProto::new();
    op.domain = String::new();
    op.version = OPSET;
    m.opset_import = vec![op];
    m.producer_name = PRODUCER.into();
    m.producer_version = env!("CARGO_PKG_VERSION").into();
    m.domain = "org.shearguard".into();
    m.model_version = 1;
    m.doc_string = "shearguard policy (see the README, \"Policy file\")".into();
    m.graph = Some(g).into();
    m.metadata_props = file_metadata(net)
        .into_iter()
        .map(|(k, v)| {
            let mut e = StringStringEntryProto::new();
            e.key = k;
            e.value = v;
            e
        })
        .collect();
    Ok(m)
}

/// The policy file's bytes.
///
/// # Errors
/// [`PolicyError::Invalid`] if the network is malformed.
pub fn to_onnx_bytes(net: &PolicyNet) -> Result<Vec<u8>, PolicyError> {
    to_model(net)?
        .write_to_bytes()
        .map_err(|e| format_err(format!("encoding the model: {e}")))
}

/// Write the policy file atomically (a temporary sibling, then a rename).
///
/// # Errors
/// [`PolicyError::Invalid`] for a malformed network, [`PolicyError::Io`] naming the file.
pub fn write_onnx(net: &PolicyNet, path: &Path) -> Result<(), PolicyError> {
    let bytes = to_onnx_bytes(net)?;
    Ok(write_atomic(path, &bytes)?)
}

impl From<shearguard_core::fsutil::WriteError> for PolicyError {
    fn from(e: shearguard_core::fsutil::WriteError) -> Self {
        PolicyError::Io {
            path: e.path,
            cause: e.cause,
        }
    }
}

/// Parse a model (no structural checks).
///
/// # Errors
/// [`PolicyError::Format`] if the bytes are not an ONNX model.
pub fn parse_model(bytes: &[u8]) -> Result<ModelProto, PolicyError> {
    if bytes.is_empty() {
        return Err(format_err("the file is empty"));
    }
    ModelProto::parse_from_bytes(bytes)
        .map_err(|e| format_err(format!("not an ONNX model (protobuf: {e})")))
}

fn metadata_of(m: &ModelProto) -> Result<BTreeMap<String, String>, PolicyError> {
    let mut out = BTreeMap::new();
    for e in &m.metadata_props {
        if out.insert(e.key.clone(), e.value.clone()).is_some() {
            return Err(format_err(format!(
                "metadata key `{}` appears twice",
                e.key
            )));
        }
    }
    Ok(out)
}

/// The `metadata_props` of a policy file.
///
/// # Errors
/// [`PolicyError::Format`] if the bytes are not an ONNX model or a key repeats.
pub fn read_metadata(bytes: &[u8]) -> Result<BTreeMap<String, String>, PolicyError> {
    metadata_of(&parse_model(bytes)?)
}

/// Read a policy file's metadata from disk.
///
/// # Errors
/// [`PolicyError::File`] naming the file.
pub fn read_metadata_file(path: &Path) -> Result<BTreeMap<String, String>, PolicyError> {
    read_bytes(path).and_then(|b| read_metadata(&b).map_err(|e| e.in_file(path)))
}

/// Read a file.
///
/// # Errors
/// [`PolicyError::Io`] naming the file.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, PolicyError> {
    std::fs::read(path).map_err(|cause| PolicyError::Io {
        path: path.to_path_buf(),
        cause,
    })
}

/// Parse a policy file from disk.
///
/// # Errors
/// [`PolicyError::File`] naming the file.
pub fn read_onnx(path: &Path) -> Result<PolicyNet, PolicyError> {
    read_bytes(path).and_then(|b| from_onnx_bytes(&b).map_err(|e| e.in_file(path)))
}

/// A float32 initializer.
struct Init<'a> {
    dims: &'a [i64],
    data: Vec<f32>,
}

fn initializers(g: &GraphProto) -> Result<BTreeMap<&str, Init<'_>>, PolicyError> {
    let mut out = BTreeMap::new();
    for t in &g.initializer {
        let name = t.name.as_str();
        if t.data_type != DataType::FLOAT as i32 {
            return Err(format_err(format!(
                "initializer `{name}` has data type {}, expected float32 (1)",
                t.data_type
            )));
        }
        if !t.external_data.is_empty() {
            return Err(format_err(format!(
                "initializer `{name}` uses external data"
            )));
        }
        if t.dims.iter().any(|&d| d < 0) {
            return Err(format_err(format!(
                "initializer `{name}` has a negative dimension"
            )));
        }
        let count = t
            .dims
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d as usize))
            .ok_or_else(|| format_err(format!("initializer `{name}` is too large")))?;
        let data: Vec<f32> = if !t.raw_data.is_empty() {
            if t.raw_data.len() != 4 * count {
                return Err(format_err(format!(
                    "initializer `{name}` has {} bytes of data, its shape {:?} needs {}",
                    t.raw_data.len(),
                    t.dims,
                    4usize.saturating_mul(count)
                )));
            }
            t.raw_data
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        } else {
            if t.float_data.len() != count {
                return Err(format_err(format!(
                    "initializer `{name}` has {} numbers, its shape {:?} needs {count}",
                    t.float_data.len(),
                    t.dims
                )));
            }
            t.float_data.clone()
        };
        if out
            .insert(
                name,
                Init {
                    dims: &t.dims,
                    data,
                },
            )
            .is_some()
        {
            return Err(format_err(format!("initializer `{name}` appears twice")));
        }
    }
    Ok(out)
}

/// The `[batch, width]` float32 shape of a graph input/output; returns the width.
fn io_width(v: &ValueInfoProto, what: &str) -> Result<usize, PolicyError> {
    let bad = |why: &str| format_err(format!("{what} `{}`: {why}", v.name));
    let Some(type_proto::Value::TensorType(tt)) = v.type_.as_ref().and_then(|t| t.value.as_ref())
    else {
        return Err(bad("not a tensor"));
    };
    if tt.elem_type != DataType::FLOAT as i32 {
        return Err(bad(&format!(
            "element type {}, expected float32 (1)",
            tt.elem_type
        )));
    }
    let Some(shape) = tt.shape.as_ref() else {
        return Err(bad("no shape"));
    };
    if shape.dim.len() != 2 {
        return Err(bad(&format!(
            "rank {}, expected 2 ([batch, n])",
            shape.dim.len()
        )));
    }
    match shape.dim[1].value {
        Some(dimension::Value::DimValue(w)) if w > 0 => Ok(w as usize),
        _ => Err(bad("the second dimension is not a fixed positive size")),
    }
}

/// Check a node: op type, inputs, attributes (only those listed, with those values).
fn expect_node<'a>(
    nodes: &'a [NodeProto],
    k: &mut usize,
    op: &str,
    inputs: &[&str],
    ints: &[(&str, i64)],
) -> Result<&'a str, PolicyError> {
    let Some(nd) = nodes.get(*k) else {
        return Err(format_err(format!(
            "the graph ends after {k} nodes; expected a {op} node next",
            k = *k
        )));
    };
    let at = format!("node {} (`{}`)", *k, nd.name);
    *k += 1;
    if nd.op_type != op || !nd.domain.is_empty() {
        return Err(format_err(format!(
            "{at} is {}{}{}; expected {op} (this reader accepts only the graph shearguard writes)",
            nd.domain,
            if nd.domain.is_empty() { "" } else { ":" },
            nd.op_type
        )));
    }
    if nd.input.len() != inputs.len()
        || nd.input.iter().zip(inputs).any(|(a, b)| a != b)
        || nd.output.len() != 1
    {
        return Err(format_err(format!(
            "{at} ({op}) maps {:?} to {:?}; expected {inputs:?} to one output",
            nd.input, nd.output
        )));
    }
    for a in &nd.attribute {
        let ok = match ints.iter().find(|(n, _)| *n == a.name) {
            Some(&(_, v)) => a.type_.enum_value() == Ok(AttributeType::INT) && a.i == v,
            // Gemm's defaults, stated explicitly, are fine.
            None if op == "Gemm" => match a.name.as_str() {
                "alpha" | "beta" => a.type_.enum_value() == Ok(AttributeType::FLOAT) && a.f == 1.0,
                "transA" => a.type_.enum_value() == Ok(AttributeType::INT) && a.i == 0,
                _ => false,
            },
            None => false,
        };
        if !ok {
            return Err(format_err(format!(
                "{at} ({op}) has an unexpected attribute `{}`",
                a.name
            )));
        }
    }
    for (name, _) in ints {
        if !nd.attribute.iter().any(|a| a.name == *name) {
            return Err(format_err(format!("{at} ({op}) lacks attribute `{name}`")));
        }
    }
    Ok(nd.output[0].as_str())
}

fn take<'a>(
    inits: &mut BTreeMap<&str, Init<'a>>,
    name: &str,
    dims: &[usize],
) -> Result<Vec<f32>, PolicyError> {
    let t = inits
        .remove(name)
        .ok_or_else(|| format_err(format!("no initializer `{name}`")))?;
    if t.dims.len() != dims.len() || t.dims.iter().zip(dims).any(|(&a, &b)| a as usize != b) {
        return Err(format_err(format!(
            "initializer `{name}` has shape {:?}, expected {dims:?}",
            t.dims
        )));
    }
    Ok(t.data)
}

fn scalar_is(
    inits: &mut BTreeMap<&str, Init<'_>>,
    name: &str,
    want: f32,
) -> Result<(), PolicyError> {
    let v = take(inits, name, &[])?;
    if v[0] != want {
        return Err(format_err(format!(
            "initializer `{name}` is {}, expected {want}",
            v[0]
        )));
    }
    Ok(())
}

/// A variance whose f32 `sqrt(var + 1e-8)` is exactly `std`, so a parsed policy computes what
/// the file computes, bit for bit.
fn var_from_std(std: f32) -> Option<f32> {
    let near = |x: f32, k: i32| {
        // f32 values within k ulps of x.
        let b = x.to_bits() as i64;
        (-(k as i64)..=k as i64).filter_map(move |d| {
            let v = f32::from_bits(u32::try_from(b + d).ok()?);
            v.is_finite().then_some(v)
        })
    };
    let first_guess = (std as f64 * std as f64 - OBS_VAR_EPS as f64).max(0.0) as f32;
    near(first_guess, 8)
        .filter(|v| *v >= 0.0)
        .find(|v| (v + OBS_VAR_EPS).sqrt() == std)
        .or_else(|| {
            // Var = 0 region (std ≈ 1e-4) and the sign boundary.
            ((0.0f32 + OBS_VAR_EPS).sqrt() == std).then_some(0.0)
        })
}

/// Parse a policy file written by [`to_onnx_bytes`] back into the network it holds (the exact
/// graph shape is required; anything else is refused naming the first difference).
///
/// # Errors
/// [`PolicyError::Format`] for a file that is not such a policy, [`PolicyError::Invalid`] if
/// the network it holds is malformed.
pub fn from_onnx_bytes(bytes: &[u8]) -> Result<PolicyNet, PolicyError> {
    let m = parse_model(bytes)?;
    if m.ir_version != IR_VERSION {
        return Err(format_err(format!(
            "ir_version {}, expected {IR_VERSION}",
            m.ir_version
        )));
    }
    if !m
        .opset_import
        .iter()
        .any(|o| o.domain.is_empty() && o.version == OPSET)
        || m.opset_import.len() != 1
    {
        return Err(format_err(format!(
            "opset imports {:?}, expected only the default domain at {OPSET}",
            m.opset_import
                .iter()
                .map(|o| format!("{}:{}", o.domain, o.version))
                .collect::<Vec<_>>()
        )));
    }
    let Some(g) = m.graph.as_ref() else {
        return Err(format_err("the model has no graph"));
    };
    if g.input.len() != 1 || g.input[0].name != INPUT {
        return Err(format_err(format!(
            "graph inputs {:?}, expected one input `{INPUT}`",
            g.input.iter().map(|v| &v.name).collect::<Vec<_>>()
        )));
    }
    if g.output.len() != 1 || g.output[0].name != OUTPUT {
        return Err(format_err(format!(
            "graph outputs {:?}, expected one output `{OUTPUT}`",
            g.output.iter().map(|v| &v.name).collect::<Vec<_>>()
        )));
    }
    if !g.sparse_initializer.is_empty() {
        return Err(format_err("the graph has sparse initializers"));
    }
    let n = io_width(&g.input[0], "input")?;
    let n_act = io_width(&g.output[0], "output")?;
    if n_act != N_ACTIONS {
        return Err(format_err(format!(
            "output `{OUTPUT}` has {n_act} channels, expected {N_ACTIONS}"
        )));
    }
    let mut inits = initializers(g)?;
    let nodes = &g.node[..];
    let mut k = 0;

    let x = expect_node(nodes, &mut k, "Sub", &[INPUT, "obs_mean"], &[])?;
    let x = expect_node(nodes, &mut k, "Div", &[x, "obs_std"], &[])?;
    let mut x = expect_node(
        nodes,
        &mut k,
        "Clip",
        &[x, "obs_clip_min", "obs_clip_max"],
        &[],
    )?;
    let obs_mean = take(&mut inits, "obs_mean", &[n])?;
    let obs_std = take(&mut inits, "obs_std", &[n])?;
    scalar_is(&mut inits, "obs_clip_min", -OBS_CLIP)?;
    scalar_is(&mut inits, "obs_clip_max", OBS_CLIP)?;
    let obs_var = obs_std
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            var_from_std(s).ok_or_else(|| {
                format_err(format!(
                    "obs_std[{i}] = {s} is not sqrt(var + 1e-8) for any variance var ≥ 0"
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;

    let dense = |inits: &mut BTreeMap<&str, Init<'_>>,
                 prefix: &str,
                 n_in: usize|
     -> Result<Dense, PolicyError> {
        let w_name = format!("{prefix}_weight");
        let n_out = match inits.get(w_name.as_str()) {
            Some(t) if t.dims.len() == 2 && t.dims[0] > 0 => t.dims[0] as usize,
            Some(t) => {
                return Err(format_err(format!(
                    "initializer `{w_name}` has shape {:?}, expected [n_out, {n_in}]",
                    t.dims
                )));
            }
            None => return Err(format_err(format!("no initializer `{w_name}`"))),
        };
        Ok(Dense {
            n_in,
            n_out,
            weight: take(inits, &w_name, &[n_out, n_in])?,
            bias: take(inits, &format!("{prefix}_bias"), &[n_out])?,
        })
    };
    let mut hidden = Vec::new();
    let mut n_in = n;
    loop {
        // A Gemm followed by Tanh is a hidden layer; by Clip, the output layer.
        let is_hidden = match nodes.get(k + 1) {
            Some(nd) if nd.domain.is_empty() && nd.op_type == "Tanh" => true,
            Some(nd) if nd.domain.is_empty() && nd.op_type == "Clip" => false,
            Some(nd) => {
                return Err(format_err(format!(
                    "node {} (`{}`) is {}; expected Tanh (a hidden layer) or Clip (the action)",
                    k + 1,
                    nd.name,
                    nd.op_type
                )));
            }
            None => {
                return Err(format_err(format!(
                    "the graph ends after {} nodes, inside the MLP",
                    nodes.len()
                )));
            }
        };
        let prefix = if is_hidden {
            format!("hidden{}", hidden.len())
        } else {
            "output".to_string()
        };
        let w = format!("{prefix}_weight");
        let b = format!("{prefix}_bias");
        let z = expect_node(nodes, &mut k, "Gemm", &[x, &w, &b], &[("transB", 1)])?;
        let d = dense(&mut inits, &prefix, n_in)?;
        n_in = d.n_out;
        if !is_hidden {
            if d.n_out != N_ACTIONS {
                return Err(format_err(format!(
                    "output layer has {} outputs, expected {N_ACTIONS}",
                    d.n_out
                )));
            }
            x = z;
            hidden.push(d);
            break;
        }
        x = expect_node(nodes, &mut k, "Tanh", &[z], &[])?;
        hidden.push(d);
    }
    let output = hidden.pop().expect("the loop ends with the output layer");
    let x = expect_node(
        nodes,
        &mut k,
        "Clip",
        &[x, "action_clip_min", "action_clip_max"],
        &[],
    )?;
    let x = expect_node(nodes, &mut k, "Mul", &[x, "action_half_range"], &[])?;
    let x = expect_node(nodes, &mut k, "Add", &[x, "action_mid"], &[])?;
    if x != OUTPUT {
        return Err(format_err(format!(
            "the last node writes `{x}`, expected `{OUTPUT}`"
        )));
    }
    if k != nodes.len() {
        return Err(format_err(format!(
            "{} unexpected nodes after the action map",
            nodes.len() - k
        )));
    }
    scalar_is(&mut inits, "action_clip_min", -1.0)?;
    scalar_is(&mut inits, "action_clip_max", 1.0)?;
    let half = take(&mut inits, "action_half_range", &[N_ACTIONS])?;
    let mid = take(&mut inits, "action_mid", &[N_ACTIONS])?;
    if let Some(name) = inits.keys().next() {
        return Err(format_err(format!("unused initializer `{name}`")));
    }

    // Tensor names must be unique (a node output may not shadow another tensor).
    let mut names: Vec<&str> = nodes.iter().map(|nd| nd.output[0].as_str()).collect();
    names.extend(g.initializer.iter().map(|t| t.name.as_str()));
    names.push(INPUT);
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(format_err(format!("tensor `{}` is defined twice", w[0])));
    }

    let mut metadata = metadata_of(&m)?;
    let obs_layout = parse_observation_layout(&metadata)?;
    let act_layout = parse_action_layout(&metadata)?;
    for key in RESERVED_METADATA {
        metadata.remove(key);
    }
    if obs_layout.fields.len() != n {
        return Err(format_err(format!(
            "observation_layout lists {} fields, the graph input has {n}",
            obs_layout.fields.len()
        )));
    }
    if act_layout.len() != N_ACTIONS {
        return Err(format_err(format!(
            "action_layout lists {} channels, expected {N_ACTIONS}",
            act_layout.len()
        )));
    }
    let action_low: [f32; N_ACTIONS] = std::array::from_fn(|i| act_layout[i].low);
    let action_high: [f32; N_ACTIONS] = std::array::from_fn(|i| act_layout[i].high);
    let net = PolicyNet {
        layout: obs_layout.layout,
        obs_names: obs_layout.fields.iter().map(|f| f.name.clone()).collect(),
        obs_units: obs_layout.fields.iter().map(|f| f.unit.clone()).collect(),
        obs_mean,
        obs_var,
        hidden,
        output,
        action_low,
        action_high,
        metadata,
    };
    // The graph's action map must be the one its action_layout states.
    let (h2, m2) = (net.action_half_range(), net.action_mid());
    for i in 0..N_ACTIONS {
        if half[i] != h2[i] || mid[i] != m2[i] {
            return Err(format_err(format!(
                "action {i} (`{}`): the graph maps to mid {} ± {}, action_layout states [{}, {}]",
                act_layout[i].name, mid[i], half[i], action_low[i], action_high[i]
            )));
        }
    }
    let space = net.action_space().map_err(format_err)?;
    for (i, (f, want)) in act_layout.iter().zip(space.fields()).enumerate() {
        if f.name != want.name || f.unit != want.unit {
            return Err(PolicyError::Layout {
                field: format!("action_layout[{i}]"),
                expected: format!("{} ({})", want.name, want.unit),
                found: format!("{} ({})", f.name, f.unit),
            });
        }
    }
    net.validate()
        .map_err(|e| format_err(format!("the network it holds: {e}")))?;
    Ok(net)
}

/// A policy file in brief (`shearguard policy show`).
#[derive(Debug, Clone, Serialize)]
pub struct PolicyInfo {
    /// File size, bytes.
    pub file_bytes: usize,
    /// ONNX IR version.
    pub ir_version: i64,
    /// Opset imports, `domain:version`.
    pub opset: Vec<String>,
    /// `producer_name producer_version`.
    pub producer: String,
    /// The observation layout (if the metadata has a readable one).
    pub observation_layout: Option<ObservationLayoutMeta>,
    /// The action layout (if readable).
    pub action_layout: Option<Vec<ActionFieldMeta>>,
    /// The other metadata.
    pub metadata: BTreeMap<String, String>,
    /// The MLP, if the graph is the one shearguard writes.
    pub network: Option<NetworkInfo>,
    /// Why the graph was not read as a shearguard MLP (or why a layout is unreadable).
    pub problems: Vec<String>,
}

/// The MLP of a policy file.
#[derive(Debug, Clone, Serialize)]
pub struct NetworkInfo {
    /// Observation channels.
    pub n_obs: usize,
    /// Hidden widths (tanh).
    pub hidden: Vec<usize>,
    /// Weights and biases.
    pub parameters: usize,
}

/// Summarise a policy file. Anything short of "not an ONNX model" is reported in
/// [`PolicyInfo::problems`] rather than refused.
///
/// # Errors
/// [`PolicyError::Format`] if the bytes are not an ONNX model.
pub fn describe(bytes: &[u8]) -> Result<PolicyInfo, PolicyError> {
    let m = parse_model(bytes)?;
    let mut problems = Vec::new();
    let mut metadata = metadata_of(&m).unwrap_or_else(|e| {
        problems.push(e.to_string());
        m.metadata_props
            .iter()
            .map(|e| (e.key.clone(), e.value.clone()))
            .collect()
    });
    let observation_layout = parse_observation_layout(&metadata)
        .map_err(|e| problems.push(e.to_string()))
        .ok();
    let action_layout = parse_action_layout(&metadata)
        .map_err(|e| problems.push(e.to_string()))
        .ok();
    for k in RESERVED_METADATA {
        metadata.remove(k);
    }
    let network = match from_onnx_bytes(bytes) {
        Ok(net) => Some(NetworkInfo {
            n_obs: net.n_obs(),
            hidden: net.hidden.iter().map(|d| d.n_out).collect(),
            parameters: net
                .hidden
                .iter()
                .chain([&net.output])
                .map(|d| d.weight.len() + d.bias.len())
                .sum(),
        }),
        Err(e) => {
            problems.push(e.to_string());
            None
        }
    };
    problems.dedup();
    Ok(PolicyInfo {
        file_bytes: bytes.len(),
        ir_version: m.ir_version,
        opset: m
            .opset_import
            .iter()
            .map(|o| {
                let d = if o.domain.is_empty() {
                    "ai.onnx"
                } else {
                    &o.domain
                };
                format!("{d}:{}", o.version)
            })
            .collect(),
        producer: format!("{} {}", m.producer_name, m.producer_version),
        observation_layout,
        action_layout,
        metadata,
        network,
        problems,
    })
}

impl PolicyInfo {
    /// Human-readable lines.
    pub fn to_lines(&self) -> Vec<String> {
        let mut l = vec![
            format!(
                "file          {} bytes, ONNX IR {}, opset {}, producer {}",
                self.file_bytes,
                self.ir_version,
                self.opset.join(" "),
                self.producer
            ),
            match &self.network {
                Some(n) => format!(
                    "network       obs[{}] -> {} -> action[4] (tanh; {} parameters)",
                    n.n_obs,
                    if n.hidden.is_empty() {
                        "(linear)".to_string()
                    } else {
                        n.hidden
                            .iter()
                            .map(|h| h.to_string())
                            .collect::<Vec<_>>()
                            .join(" -> ")
                    },
                    n.parameters
                ),
                None => "network       (not a shearguard MLP graph)".to_string(),
            },
        ];
        if let Some(o) = &self.observation_layout {
            l.push(format!(
                "observation   layout `{}`, {} fields:",
                o.layout,
                o.fields.len()
            ));
            for (i, f) in o.fields.iter().enumerate() {
                l.push(format!("  {i:>2}  {:<22} {}", f.name, f.unit));
            }
        }
        if let Some(a) = &self.action_layout {
            l.push("action        (canonical −1 → low, +1 → high)".to_string());
            for (i, f) in a.iter().enumerate() {
                l.push(format!(
                    "  {i:>2}  {:<22} {:<4} [{}, {}]",
                    f.name, f.unit, f.low, f.high
                ));
            }
        }
        l.push("metadata".to_string());
        for (k, v) in &self.metadata {
            l.push(format!("  {k:<20} {v}"));
        }
        for p in &self.problems {
            l.push(format!("problem       {p}"));
        }
        l
    }
}

/// Parse an observation CSV for `shearguard policy eval`: a header naming the policy's
/// observations in order (`names`), then one row of numbers per observation. Returns the
/// row-major values and the row count.
///
/// # Errors
/// [`PolicyError::Csv`] naming the line (and column).
pub fn parse_obs_csv(text: &str, names: &[String]) -> Result<(Vec<f32>, usize), PolicyError> {
    let csv = |line: usize, reason: String| PolicyError::Csv { line, reason };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((hl, header)) = lines.next() else {
        return Err(csv(1, "empty file; expected a header row".into()));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols.len() != names.len() || cols.iter().zip(names).any(|(a, b)| a != b) {
        return Err(csv(
            hl,
            format!(
                "header `{}` must name the policy's observations in order: {}",
                header,
                names.join(",")
            ),
        ));
    }
    let mut data = Vec::new();
    let mut n = 0;
    for (ln, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != names.len() {
            return Err(csv(
                ln,
                format!("{} values, expected {}", cells.len(), names.len()),
            ));
        }
        for (c, name) in cells.iter().zip(names) {
            let v: f32 = c
                .parse()
                .map_err(|_| csv(ln, format!("`{name}`: `{c}` is not a number")))?;
            if !v.is_finite() {
                return Err(csv(ln, format!("`{name}`: {v} is not finite")));
            }
            data.push(v);
        }
        n += 1;
    }
    if n == 0 {
        return Err(csv(hl, "no observation rows after the header".into()));
    }
    Ok((data, n))
}

/// Write actions as CSV: the header of `net`'s action space (the surfaces:
/// `throttle,elevator_rad,rudder_rad,aileron_rad`), then one row per action (f32 in the
/// shortest form that reads back exactly).
///
/// # Errors
/// The writer's.
pub fn write_actions_csv(
    w: &mut impl std::io::Write,
    net: &PolicyNet,
    actions: &[[f32; N_ACTIONS]],
) -> std::io::Result<()> {
    let space = net.action_space().unwrap_or_default();
    let header: Vec<&str> = space.fields().iter().map(|f| f.name).collect();
    writeln!(w, "{}", header.join(","))?;
    for a in actions {
        writeln!(w, "{},{},{},{}", a[0], a[1], a[2], a[3])?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::format::obs::{ObsLayout, action_bounds};
    use crate::format::policy::RandomSpec;
    use shearguard_core::sim::aircraft::Aircraft;

    fn net(seed: u64, hidden: Vec<usize>) -> PolicyNet {
        let l = ObsLayout::Instruments;
        let (lo, hi) = action_bounds(&Aircraft::b737_800("paper").unwrap().profile);
        PolicyNet::random(
            &RandomSpec {
                layout: l.name().into(),
                obs_names: l.fields().iter().map(|f| f.name.into()).collect(),
                obs_units: l.fields().iter().map(|f| f.unit.into()).collect(),
                hidden,
                action_low: lo,
                action_high: hi,
            },
            seed,
        )
    }

    #[test]
    fn round_trip_is_exact() {
        for (seed, hidden) in [(1, vec![8, 8]), (2, vec![]), (3, vec![5, 6, 7])] {
            let mut a = net(seed, hidden);
            a.metadata.insert("note".into(), "ünïcode ✓".into());
            let bytes = to_onnx_bytes(&a).unwrap();
            let b = from_onnx_bytes(&bytes).unwrap();
            let mut a_meta = a.clone();
            a_meta.metadata.insert(
                "shearguard_version".into(),
                env!("CARGO_PKG_VERSION").into(),
            );
            a_meta.metadata.insert(
                "git_revision".into(),
                shearguard_core::host::GIT_REVISION.into(),
            );
            // Same network, same forward bit for bit (obs_var may differ in the last ulp but
            // gives the same std).
            assert_eq!(a.obs_std(), b.obs_std());
            assert_eq!(a.hidden, b.hidden);
            assert_eq!(a.output, b.output);
            assert_eq!(a_meta.metadata, b.metadata);
            let obs: Vec<f32> = (0..16).map(|i| i as f32 * 3.1 - 20.0).collect();
            assert_eq!(a.forward(&obs), b.forward(&obs));
            // And the re-export is byte-identical.
            assert_eq!(to_onnx_bytes(&b).unwrap(), bytes);
        }
    }

    #[test]
    fn metadata_carries_the_layouts() {
        let a = net(4, vec![4]);
        let meta = read_metadata(&to_onnx_bytes(&a).unwrap()).unwrap();
        let ol = parse_observation_layout(&meta).unwrap();
        assert_eq!(ol.layout, "instruments");
        assert_eq!(ol.fields.len(), 16);
        assert_eq!(ol.fields[6].name, "airspeed_rate_mps2");
        assert_eq!(ol.fields[6].unit, "m/s^2");
        let al = parse_action_layout(&meta).unwrap();
        assert_eq!(
            al.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(),
            ["throttle", "elevator_rad", "rudder_rad", "aileron_rad"]
        );
        assert_eq!(al[1].low, a.action_low[1]);
        for k in [
            "algorithm",
            "scenarios",
            "seed",
            "git_revision",
            "shearguard_version",
        ] {
            assert!(meta.contains_key(k), "{k}");
        }
        assert_eq!(meta["seed"], "4");
    }

    #[test]
    fn var_recovery_reproduces_std() {
        for v in [0.0f32, 1e-12, 1e-8, 3e-8, 1e-4, 0.37, 1.0, 7.5, 1e4, 3.3e7] {
            let s = (v + OBS_VAR_EPS).sqrt();
            let r = var_from_std(s).unwrap();
            assert_eq!((r + OBS_VAR_EPS).sqrt(), s, "var {v}");
        }
        assert!(var_from_std(1e-5).is_none(), "std below sqrt(eps)");
    }

    #[test]
    fn refuses_other_graphs_and_garbage() {
        let a = net(5, vec![6]);
        let bytes = to_onnx_bytes(&a).unwrap();
        // Truncations never panic and always fail.
        for cut in [0, 1, 10, bytes.len() / 3, bytes.len() / 2, bytes.len() - 1] {
            assert!(from_onnx_bytes(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        assert!(
            from_onnx_bytes(b"hello, this is not a model")
                .unwrap_err()
                .to_string()
                .contains("not")
        );
        // A different op.
        let mut m = to_model(&a).unwrap();
        m.graph.as_mut().unwrap().node[4].op_type = "Relu".into();
        let e = from_onnx_bytes(&m.write_to_bytes().unwrap()).unwrap_err();
        assert!(e.to_string().contains("Relu"), "{e}");
        // A changed constant.
        let mut m = to_model(&a).unwrap();
        let t = m
            .graph
            .as_mut()
            .unwrap()
            .initializer
            .iter_mut()
            .find(|t| t.name == "action_mid")
            .unwrap();
        t.raw_data[0] ^= 1;
        let e = from_onnx_bytes(&m.write_to_bytes().unwrap()).unwrap_err();
        assert!(e.to_string().contains("action 0"), "{e}");
        // A wrong opset.
        let mut m = to_model(&a).unwrap();
        m.opset_import[0].version = 13;
        assert!(
            from_onnx_bytes(&m.write_to_bytes().unwrap())
                .unwrap_err()
                .to_string()
                .contains("opset")
        );
        // Bit flips anywhere: an error or a policy, never a panic.
        for i in (0..bytes.len()).step_by(7) {
            let mut b = bytes.clone();
            b[i] ^= 0x5a;
            let _ = from_onnx_bytes(&b);
            let _ = read_metadata(&b);
        }
    }

    #[test]
    fn obs_csv_is_strict() {
        let names: Vec<String> = ["a_m", "b_rad"].map(String::from).to_vec();
        let (v, n) = parse_obs_csv("a_m,b_rad\n1,2.5\n\n-3e2, 0.125\n", &names).unwrap();
        assert_eq!((v, n), (vec![1.0, 2.5, -300.0, 0.125], 2));
        for (text, needle) in [
            ("", "line 1"),
            ("b_rad,a_m\n1,2\n", "line 1: header"),
            ("a_m,b_rad\n1\n", "line 2: 1 values"),
            ("a_m,b_rad\n1,2\n1,x\n", "line 3: `b_rad`: `x`"),
            ("a_m,b_rad\n1,inf\n", "line 2: `b_rad`"),
            ("a_m,b_rad\n", "no observation rows"),
        ] {
            let e = parse_obs_csv(text, &names).unwrap_err().to_string();
            assert!(e.contains(needle), "`{e}` should contain `{needle}`");
        }
        let mut out = Vec::new();
        write_actions_csv(&mut out, &net(1, vec![4]), &[[0.1, -0.2, 0.0, 1e-7]]).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "throttle,elevator_rad,rudder_rad,aileron_rad\n0.1,-0.2,0,0.0000001\n"
        );
    }

    #[test]
    fn describe_reports_foreign_graphs() {
        let a = net(8, vec![3, 2]);
        let info = describe(&to_onnx_bytes(&a).unwrap()).unwrap();
        assert!(info.problems.is_empty(), "{:?}", info.problems);
        let n = info.network.as_ref().unwrap();
        assert_eq!(n.hidden, vec![3, 2]);
        assert_eq!(n.parameters, 16 * 3 + 3 + 3 * 2 + 2 + 2 * 4 + 4);
        assert!(
            info.to_lines()
                .iter()
                .any(|l| l.contains("airspeed_rate_mps2"))
        );
        let mut m = to_model(&a).unwrap();
        m.graph.as_mut().unwrap().node[4].op_type = "Relu".into();
        let info = describe(&m.write_to_bytes().unwrap()).unwrap();
        assert!(info.network.is_none());
        assert!(info.problems[0].contains("Relu"), "{:?}", info.problems);
        assert!(info.observation_layout.is_some());
    }

    #[test]
    fn invalid_nets_are_not_exported() {
        let mut a = net(6, vec![3]);
        a.obs_var[0] = f32::NAN;
        assert!(matches!(
            to_onnx_bytes(&a).unwrap_err(),
            PolicyError::Invalid { .. }
        ));
    }

    #[test]
    fn write_is_atomic_and_leaves_no_temp() {
        let dir = std::env::temp_dir().join(format!("sg-onnx-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let p = dir.join("sub").join("p.onnx");
        let a = net(7, vec![4]);
        write_onnx(&a, &p).unwrap();
        assert_eq!(read_onnx(&p).unwrap().output, a.output);
        let names: Vec<_> = std::fs::read_dir(p.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("p.onnx")]);
        let e = read_onnx(&dir.join("missing.onnx"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.onnx"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
