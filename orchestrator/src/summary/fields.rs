//! How some fields are written: a NaN as `null`, the transport by
//! name, the schema of the fields tagged by `kind`.

/// `serde_json` writes a NaN or infinite float as `null` (a failed
/// experiment without a trace has NaN residuals); such a field reads back
/// as NaN.
pub(super) mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(*v)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    /// The same for every element of a list.
    pub mod vec {
        use serde::{Deserialize, Deserializer, Serialize, Serializer};

        pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
            v.serialize(s)
        }

        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
            let v = Vec::<Option<f64>>::deserialize(d)?;
            Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
        }
    }
}

pub(super) fn nan() -> f64 {
    f64::NAN
}

/// The transport a run used: its name, or `none` in-process.
pub(super) mod transport_name {
    use node::protocol::TransportKind;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<TransportKind>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(t) => t.serialize(s),
            None => s.serialize_str("none"),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<TransportKind>, D::Error> {
        let name = String::deserialize(d)?;
        if name == "none" {
            return Ok(None);
        }
        TransportKind::deserialize(serde::de::value::StrDeserializer::<D::Error>::new(&name))
            .map(Some)
    }
}

/// The schemas of the fields tagged by `kind`: an object whose `kind` is
/// one of the names the code lists, with that kind's own keys.
pub(super) mod tagged {
    use schemars::{Schema, SchemaGenerator, json_schema};
    use shared::algorithm::AlgorithmKind;
    use shared::compress::CodecId;

    fn of(kinds: Vec<&'static str>) -> Schema {
        json_schema!({
            "type": "object",
            "required": ["kind"],
            "properties": { "kind": { "type": "string", "enum": kinds } },
            "additionalProperties": true
        })
    }

    pub fn algorithm(_: &mut SchemaGenerator) -> Schema {
        of(AlgorithmKind::ALL.iter().map(|k| k.name()).collect())
    }

    pub fn compressor(_: &mut SchemaGenerator) -> Schema {
        of(CodecId::ALL.iter().map(|c| c.name()).collect())
    }
}
