//! Every message schema passes the rules of the JSON-Schema parser of Foxglove and Lichtblick
//! (`parseJsonSchema` in their `packages/mcap-support`, which turns a channel's schema into the
//! fields their panels plot), restated here: the parser is not published on npm by itself. Its
//! rules, as read in its source: the schema is an object with `properties`; a field is either a
//! `oneOf` whose every alternative is a numeric `const`, or has one `type` of `boolean`,
//! `string` (with no `contentEncoding` or `base64`), `number`, `integer`, `object` (its own
//! fields by the same rules) or `array`, whose `items` have one `type` of `boolean`, `string`
//! (no `contentEncoding`), `number`, `integer` or `object`. Anything else — a type list such as
//! `["number", "null"]`, `null`, no type at all — stops the parser ("Unsupported type").

use heliwind_shared::capture::AnyMessage;
use heliwind_shared::topics;
use serde_json::{Value, json};

/// Why the parser would stop on `schema`, or `Ok` when it takes it.
fn parse(schema: &Value, path: &str) -> Result<(), String> {
    if schema.get("type") != Some(&json!("object")) {
        return Err(format!("{path}: expected \"type\": \"object\""));
    }
    let props = schema
        .get("properties")
        .and_then(Value::as_object)
        .ok_or_else(|| format!("{path}: no properties"))?;
    for (name, field) in props {
        let at = format!("{path}.{name}");
        if let Some(alternatives) = field.get("oneOf") {
            let numeric = |a: &Value| a.get("const").is_some_and(Value::is_number);
            match alternatives.as_array() {
                Some(a) if a.iter().all(numeric) => continue,
                _ => return Err(format!("{at}: oneOf alternatives must have number values")),
            }
        }
        match field.get("type").and_then(Value::as_str) {
            Some("boolean" | "number" | "integer") => {}
            Some("string") => match field.get("contentEncoding") {
                None => {}
                Some(e) if e == "base64" => {}
                Some(e) => return Err(format!("{at}: unsupported contentEncoding {e}")),
            },
            Some("object") => parse(field, &at)?,
            Some("array") => {
                let items = field.get("items").unwrap_or(&Value::Null);
                match items.get("type").and_then(Value::as_str) {
                    Some("boolean" | "number" | "integer") => {}
                    Some("string") if items.get("contentEncoding").is_none() => {}
                    Some("object") => parse(items, &at)?,
                    _ => return Err(format!("{at}: unsupported type for array item")),
                }
            }
            _ => {
                return Err(format!(
                    "{at}: unsupported type {}",
                    field.get("type").unwrap_or(&Value::Null)
                ));
            }
        }
    }
    Ok(())
}

/// Every schema a heliwind file can carry: the topic table's and health's.
fn every_schema() -> Vec<&'static str> {
    let mut names: Vec<&str> = topics::ALL.iter().map(|t| t.schema).collect();
    names.extend(topics::schema_of("/health/estimator"));
    names.sort_unstable();
    names.dedup();
    names
}

#[test]
fn the_viewers_parser_takes_every_schema() {
    let names = every_schema();
    assert!(names.len() >= 14, "{names:?}");
    for name in names {
        let schema = AnyMessage::schema_json(name).unwrap_or_else(|| panic!("no schema {name}"));
        parse(&schema, name).unwrap_or_else(|e| panic!("{e}\n{schema:#}"));
    }
}

#[test]
fn the_rules_refuse_what_the_parser_refuses() {
    let field = |f: Value| json!({ "type": "object", "properties": { "x": f } });
    for refused in [
        json!({ "type": ["number", "null"] }),
        json!({ "type": "null" }),
        json!({ "description": "no type" }),
        json!({ "$ref": "#/$defs/X" }),
        json!({ "type": "array", "items": { "type": ["number", "null"] } }),
        json!({ "type": "string", "contentEncoding": "gzip" }),
        json!({ "oneOf": [{ "const": "a" }] }),
        json!({ "type": "object" }),
    ] {
        assert!(parse(&field(refused.clone()), "t").is_err(), "{refused}");
    }
    for taken in [
        json!({ "type": "number" }),
        json!({ "type": "integer", "format": "uint64", "minimum": 0 }),
        json!({ "type": "string", "contentEncoding": "base64" }),
        json!({ "type": "array", "items": { "type": "number" }, "minItems": 3 }),
        json!({ "oneOf": [{ "const": 1, "title": "A" }, { "const": 2, "title": "B" }] }),
        json!({ "type": "object", "properties": { "y": { "type": "boolean" } } }),
    ] {
        assert!(parse(&field(taken.clone()), "t").is_ok(), "{taken}");
    }
}
