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

const HTML: &str = "text/html; charset=utf-8";
const JS: &str = "text/javascript; charset=utf-8";
const CSS: &str = "text/css; charset=utf-8";

/// The page and its ES modules (`app.js` imports the others by these paths).
const ASSETS: &[(&str, Asset)] = &[
    ("/", asset(HTML, include_str!("../../web/index.html"))),
    ("/app.js", asset(JS, include_str!("../../web/app.js"))),
    (
        "/protocol.js",
        asset(JS, include_str!("../../web/protocol.js")),
    ),
    ("/view.js", asset(JS, include_str!("../../web/view.js"))),
    ("/panels.js", asset(JS, include_str!("../../web/panels.js"))),
    ("/input.js", asset(JS, include_str!("../../web/input.js"))),
    (
        "/style.css",
        asset(CSS, include_str!("../../web/style.css")),
    ),
];

const fn asset(content_type: &'static str, body: &'static str) -> Asset {
    Asset { content_type, body }
}

/// The file served at `path` (exact match; `/index.html` is `/`).
pub fn find(path: &str) -> Option<Asset> {
    let path = if path == "/index.html" { "/" } else { path };
    ASSETS.iter().find(|(p, _)| *p == path).map(|(_, a)| *a)
}
