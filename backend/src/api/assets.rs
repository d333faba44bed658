//! The dashboard: the files of `static/` (the frontend's build, committed) embedded in
//! the binary at compile time with rust-embed, so `swarm serve` needs neither Node nor
//! the source tree at run time. This is the router's fallback: unknown `/api/*` and
//! `/ws/*` paths keep the JSON 404 `no_route`; a file of `static/` is served with its
//! content type and an ETag (its SHA-256); any other path without a file extension is
//! a client-side route of the single-page app and gets `index.html`.

use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use rust_embed::RustEmbed;

/// `static/` at the workspace root (read from disk in debug builds, embedded in release).
#[derive(RustEmbed)]
#[folder = "../static/"]
struct Static;

/// The content type of a file of `static/`, by its extension.
fn content_type(path: &str) -> &'static str {
    let ext = path.rsplit_once('.').map_or("", |(_, e)| e);
    match ext {
        "html" => "text/html; charset=utf-8",
        "js" | "mjs" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "json" | "map" => "application/json",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "ico" => "image/x-icon",
        "woff2" => "font/woff2",
        "txt" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// A path of the API or the WebSockets, which never falls back to the dashboard.
fn api_path(path: &str) -> bool {
    ["/api", "/ws"]
        .iter()
        .any(|p| path == *p || path.starts_with(&format!("{p}/")))
}

/// The file a path names: `index.html` for `/` and for client-side routes (no dot in
/// the last segment), else the path itself; None for what is never a file here.
fn file_for(path: &str) -> Option<String> {
    let rel = path.trim_start_matches('/');
    if rel.split('/').any(|s| s == ".." || s == ".") || rel.contains('\\') {
        return None;
    }
    let last = rel.rsplit('/').next().unwrap_or("");
    if rel.is_empty() || !last.contains('.') {
        Some("index.html".into())
    } else {
        Some(rel.to_string())
    }
}

/// The router's fallback: the JSON 404 for the API, the dashboard otherwise.
pub async fn fallback(method: Method, uri: Uri, headers: HeaderMap) -> Response {
    let path = uri.path();
    if api_path(path) || !matches!(method, Method::GET | Method::HEAD) {
        return super::no_route().await.into_response();
    }
    let Some(file) = file_for(path).and_then(|f| Static::get(&f).map(|e| (f, e))) else {
        return super::no_route().await.into_response();
    };
    let (name, embedded) = file;
    let etag = format!("\"{}\"", hex(&embedded.metadata.sha256_hash()[..16]));
    let cached = headers
        .get(header::IF_NONE_MATCH)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.split(',').any(|t| t.trim() == etag));
    let mut resp = if cached {
        StatusCode::NOT_MODIFIED.into_response()
    } else if method == Method::HEAD {
        StatusCode::OK.into_response()
    } else {
        (StatusCode::OK, embedded.data.into_owned()).into_response()
    };
    let h = resp.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(content_type(&name)),
    );
    // File names are fixed (no content hash), so the browser revalidates every time:
    // a 304 through the ETag when nothing changed.
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    if let Ok(v) = HeaderValue::from_str(&etag) {
        h.insert(header::ETAG, v);
    }
    resp
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn api_and_socket_paths_never_fall_back() {
        for p in ["/api", "/api/", "/api/v1/nope", "/ws", "/ws/runs/1/x"] {
            assert!(api_path(p), "{p}");
        }
        for p in ["/", "/apix", "/runs/3/live", "/wsx", "/assets/app.js"] {
            assert!(!api_path(p), "{p}");
        }
    }

    #[test]
    fn client_routes_get_the_index_and_files_themselves() {
        assert_eq!(file_for("/").as_deref(), Some("index.html"));
        assert_eq!(file_for("/runs/3/live").as_deref(), Some("index.html"));
        assert_eq!(file_for("/replays/7").as_deref(), Some("index.html"));
        assert_eq!(file_for("/assets/app.js").as_deref(), Some("assets/app.js"));
        assert_eq!(file_for("/../Cargo.toml"), None);
        assert_eq!(file_for("/assets/../../x.js"), None);
        assert_eq!(
            content_type("assets/app.js"),
            "text/javascript; charset=utf-8"
        );
        assert_eq!(content_type("index.html"), "text/html; charset=utf-8");
    }

    /// The committed build has the page and the script and stylesheet it loads.
    #[test]
    fn the_build_is_embedded() {
        let index = Static::get("index.html").expect("static/index.html (npm run build)");
        let text = String::from_utf8_lossy(&index.data).into_owned();
        let assets: Vec<&str> = text
            .split("=\"/assets/")
            .skip(1)
            .map(|s| s.split('"').next().unwrap())
            .collect();
        assert!(assets.len() >= 2, "index.html loads {assets:?}");
        for a in assets {
            let file = format!("assets/{a}");
            assert!(Static::get(&file).is_some(), "index.html refers to {file}");
        }
    }
}
