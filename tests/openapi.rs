//! `api/openapi.yaml` and the router agree: every route of the router is in the spec and
//! every path and method of the spec is served; the solve parameters of the spec are exactly
//! the ones the service accepts (and `cache`); every file the spec refers to exists.
#![cfg(feature = "server")]

use std::collections::BTreeSet;

use hemibake::service::{app, asset_names, routes, Config, Service};
use serde_json::Value;
use tower::ServiceExt;

const METHODS: &[&str] = &[
    "get", "put", "post", "delete", "patch", "options", "head", "trace",
];

fn spec() -> Value {
    let text = std::fs::read_to_string("api/openapi.yaml").unwrap();
    serde_norway::from_str(&text).unwrap()
}

fn spec_routes(spec: &Value) -> BTreeSet<(String, String)> {
    let mut out = BTreeSet::new();
    for (path, item) in spec["paths"].as_object().unwrap() {
        for m in METHODS {
            if item.get(*m).is_some() {
                out.insert((path.clone(), m.to_uppercase()));
            }
        }
    }
    out
}

#[test]
fn the_spec_lists_exactly_the_routes_of_the_router() {
    let spec = spec();
    assert_eq!(spec["openapi"], "3.1.0");
    let router: BTreeSet<(String, String)> = routes()
        .into_iter()
        .flat_map(|(p, ms)| ms.iter().map(move |m| (p.to_string(), m.to_string())))
        .collect();
    assert_eq!(spec_routes(&spec), router);
}

#[test]
fn the_spec_lists_exactly_the_web_page_files() {
    let spec = spec();
    let listed: BTreeSet<&str> = spec["paths"]["/ui/{asset}"]["get"]["parameters"][0]["schema"]
        ["enum"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(listed, asset_names().collect());
}

#[test]
fn the_spec_lists_exactly_the_solve_parameters() {
    let spec = spec();
    let params: BTreeSet<String> = spec["paths"]["/v1/jobs"]["post"]["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let r = p["$ref"].as_str().unwrap();
            let name = r.rsplit('/').next().unwrap();
            let def = &spec["components"]["parameters"][name];
            assert_eq!(def["name"], name);
            assert_eq!(def["in"], "query");
            name.to_string()
        })
        .collect();
    // Besides the solve parameters, the one submission option: `cache`.
    let names: BTreeSet<String> = hemibake::params::NAMES
        .iter()
        .chain(&["cache"])
        .map(|s| s.to_string())
        .collect();
    assert_eq!(params, names);
}

fn refs(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                if k == "$ref" {
                    out.push(x.as_str().unwrap().to_string());
                }
                refs(x, out);
            }
        }
        Value::Array(a) => a.iter().for_each(|x| refs(x, out)),
        _ => {}
    }
}

#[test]
fn every_reference_of_the_spec_resolves() {
    let spec = spec();
    let mut all = Vec::new();
    refs(&spec, &mut all);
    assert!(!all.is_empty());
    for r in all {
        if let Some(local) = r.strip_prefix("#/") {
            let pointer = format!("/{local}");
            assert!(spec.pointer(&pointer).is_some(), "dangling {r}");
        } else {
            let file = format!("api/{}", r.trim_start_matches("./"));
            let text = std::fs::read(&file).unwrap_or_else(|_| panic!("{r}: no file {file}"));
            serde_json::from_slice::<Value>(&text).unwrap();
        }
    }
}

/// The router serves every method of the spec (the answer comes from a handler, not from the
/// router's fallbacks) and refuses the others with 405.
#[test]
fn the_router_serves_every_spec_route_and_no_other_method() {
    let service = Service::start(Config {
        workers: 1,
        ..Config::default()
    })
    .unwrap();
    let router = app(service.clone());
    let rt = tokio::runtime::Runtime::new().unwrap();
    let spec = spec();
    let served = spec_routes(&spec);
    let call = |method: &str, path: &str| -> (u16, String) {
        let uri = path
            .replace("{id}", "no-such-job")
            .replace("{asset}", asset_names().next().unwrap());
        let req = axum::http::Request::builder()
            .method(method)
            .uri(uri)
            .body(axum::body::Body::empty())
            .unwrap();
        rt.block_on(async {
            let r = router.clone().oneshot(req).await.unwrap();
            let status = r.status().as_u16();
            let bytes = axum::body::to_bytes(r.into_body(), 1 << 20).await.unwrap();
            let kind = serde_json::from_slice::<Value>(&bytes)
                .ok()
                .and_then(|v| v["type"].as_str().map(str::to_string))
                .unwrap_or_default();
            (status, kind)
        })
    };
    for (path, method) in &served {
        let (status, kind) = call(method, path);
        assert!(
            !kind.ends_with(":not-found") && !kind.ends_with(":method-not-allowed"),
            "{method} {path}: {status} {kind}"
        );
    }
    let paths: BTreeSet<&String> = served.iter().map(|(p, _)| p).collect();
    for path in paths {
        for m in ["GET", "POST", "PUT", "DELETE", "PATCH"] {
            if !served.contains(&(path.clone(), m.to_string())) {
                let (status, kind) = call(m, path);
                assert_eq!(status, 405, "{m} {path}");
                assert!(kind.ends_with(":method-not-allowed"));
            }
        }
    }
    service.shutdown();
}
