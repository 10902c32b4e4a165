//! The page's files, embedded from `web/` at build time: the installed binary needs no files
//! beside it, and a request can only ever name one of these exact paths.

/// One served file.
#[derive(Debug, Clone, Copy)]
pub struct Asset {
    /// The MIME type.
    pub content_type: &'static str,
    /// The contents.
    pub body: &'static str,
}

const ASSETS: &[(&str, Asset)] = &[
    (
        "/",
        Asset {
            content_type: "text/html; charset=utf-8",
            body: include_str!("../../web/index.html"),
        },
    ),
    (
        "/app.js",
        Asset {
            content_type: "text/javascript; charset=utf-8",
            body: include_str!("../../web/app.js"),
        },
    ),
    (
        "/style.css",
        Asset {
            content_type: "text/css; charset=utf-8",
            body: include_str!("../../web/style.css"),
        },
    ),
];

/// The file served at `path` (exact match; `/index.html` is `/`).
pub fn find(path: &str) -> Option<Asset> {
    let path = if path == "/index.html" { "/" } else { path };
    ASSETS.iter().find(|(p, _)| *p == path).map(|(_, a)| *a)
}
