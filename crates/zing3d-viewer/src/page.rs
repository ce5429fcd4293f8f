//! The page: one HTML template with the style sheet, the app script, three.js and the view model
//! inlined, so it opens from `file://` with no network.
//!
//! Two modes share the template: the **static** page (the graph's view model embedded) and the **live**
//! page ([`PageMode::Live`]: an empty model embedded, `<body data-live="1" data-live-api=...>`, and the
//! live panel `assets/viewer-live.html` inserted, so the app fetches its model from the server).
//!
//! Raw-text `<script>` content ends at the first `</script` and changes parsing state at `<!--`, so the
//! data is made safe for it ([`json_for_script`]) and the vendored scripts are checked by the tests never
//! to contain either sequence. Text put into HTML (the title) is escaped with [`escape_html`].

/// The page template; `{{name}}` markers are filled by [`render_page`].
const TEMPLATE: &str = include_str!("../assets/viewer.html");
/// The page's style sheet.
pub(crate) const STYLE: &str = include_str!("../assets/viewer.css");
/// The page's app, an ES module that imports three.js from a blob URL: the files of `assets/app/`
/// joined in this fixed order (with line breaks between) into one inline script, as a module cannot be
/// loaded from `file://` with `src=`. They share one module scope, so functions are called across files;
/// top-level state is set up in this order, and `main.js`, last, starts the page.
pub(crate) const APP: &str = concat!(
    include_str!("../assets/app/common.js"),
    "\n",
    include_str!("../assets/app/panel.js"),
    "\n",
    include_str!("../assets/app/scene.js"),
    "\n",
    include_str!("../assets/app/view.js"),
    "\n",
    include_str!("../assets/app/live.js"),
    "\n",
    include_str!("../assets/app/main.js"),
);
/// The live panel (session status, progress, the query box), inserted into live pages only.
const LIVE_PANEL: &str = include_str!("../assets/viewer-live.html");
/// three.js and its OrbitControls, one minified ES module (see `assets/README.md`).
pub(crate) const THREE_JS: &str = include_str!("../assets/three-0.187.0.min.js");
/// three.js's licence, inlined into the page next to the library.
pub(crate) const THREE_LICENSE: &str = include_str!("../assets/three.LICENSE");

/// JSON text made safe inside a `<script type="application/json">` element: `<`, `>` and `&` become
/// `\u003c`, `\u003e`, `\u0026` (they can only occur inside JSON strings, where the escapes mean the same
/// characters), so no `</script>` or `<!--` can appear; U+2028 and U+2029 are escaped too.
pub(crate) fn json_for_script(json: &str) -> String {
    let mut out = String::with_capacity(json.len() + json.len() / 64);
    for c in json.chars() {
        match c {
            '<' => out.push_str("\\u003c"),
            '>' => out.push_str("\\u003e"),
            '&' => out.push_str("\\u0026"),
            '\u{2028}' => out.push_str("\\u2028"),
            '\u{2029}' => out.push_str("\\u2029"),
            c => out.push(c),
        }
    }
    out
}

/// Text escaped for HTML content and attribute values.
pub(crate) fn escape_html(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Whether `text` can sit verbatim inside a raw-text `<script>` element.
#[cfg(test)]
pub(crate) fn is_script_safe(text: &str) -> bool {
    let lower = text.to_ascii_lowercase();
    !lower.contains("</script") && !lower.contains("<!--")
}

/// Fills `{{name}}` markers in one pass (inserted text is never scanned again); unknown markers are kept.
fn fill(template: &str, value: impl Fn(&str) -> Option<String>) -> String {
    let mut out = String::with_capacity(template.len());
    let mut rest = template;
    while let Some(start) = rest.find("{{") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        match after.find("}}").and_then(|end| value(&after[..end]).map(|v| (end, v))) {
            Some((end, v)) => {
                out.push_str(&v);
                rest = &after[end + 2..];
            }
            None => {
                out.push_str("{{");
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// Which page to render.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PageMode<'a> {
    /// A self-contained page of one graph.
    Static,
    /// A page that loads its model from a zing3d server and follows its changes.
    Live {
        /// The API's base URL (e.g. `/api/v1`), without a trailing slash.
        api_base: &'a str,
        /// The title was given by the caller, so the page keeps it (else it shows the building's name).
        fixed_title: bool,
    },
}

/// The attributes added to `<body>` (each with a leading space) for a mode.
fn body_attributes(mode: PageMode<'_>) -> String {
    match mode {
        PageMode::Static => String::new(),
        PageMode::Live { api_base, fixed_title } => format!(
            " data-live=\"1\" data-live-api=\"{}\"{}",
            escape_html(api_base),
            if fixed_title { " data-live-title=\"fixed\"" } else { "" }
        ),
    }
}

/// The whole page for a title, the view model's JSON and a mode.
pub(crate) fn render_page(title: &str, model_json: &str, mode: PageMode<'_>) -> String {
    let mut page = String::with_capacity(
        TEMPLATE.len()
            + STYLE.len()
            + APP.len()
            + THREE_JS.len()
            + LIVE_PANEL.len()
            + model_json.len()
            + 4096,
    );
    page.push_str(&fill(TEMPLATE, |name| match name {
        "title" => Some(escape_html(title)),
        "version" => Some(env!("CARGO_PKG_VERSION").to_owned()),
        "three_version" => Some(crate::THREE_VERSION.to_owned()),
        "style" => Some(STYLE.to_owned()),
        "body_attrs" => Some(body_attributes(mode)),
        "live_panel" => Some(match mode {
            PageMode::Static => String::new(),
            PageMode::Live { .. } => LIVE_PANEL.to_owned(),
        }),
        "model" => Some(json_for_script(model_json)),
        "three" => Some(THREE_JS.to_owned()),
        "three_license" => Some(escape_html(THREE_LICENSE)),
        "app" => Some(APP.to_owned()),
        _ => None,
    }));
    page
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_escaping_closes_no_script() {
        let v = serde_json::json!({"label": "a </script><script>alert(1)</script> <!-- x --> & \u{2028}"});
        let text = serde_json::to_string(&v).expect("serializes");
        let safe = json_for_script(&text);
        assert!(is_script_safe(&safe), "{safe}");
        assert!(!safe.contains('<') && !safe.contains('>') && !safe.contains('\u{2028}'));
        let back: serde_json::Value = serde_json::from_str(&safe).expect("still JSON");
        assert_eq!(back, v, "the escapes decode to the same text");
    }

    #[test]
    fn html_escaping() {
        assert_eq!(
            escape_html(r#"<a href="x">Tom & Jerry's</a>"#),
            "&lt;a href=&quot;x&quot;&gt;Tom &amp; Jerry&#39;s&lt;/a&gt;"
        );
    }

    #[test]
    fn vendored_scripts_are_safe_inline() {
        for (name, text) in [
            ("three", THREE_JS),
            ("app", APP),
            ("style", STYLE),
            ("licence", THREE_LICENSE),
            ("live panel", LIVE_PANEL),
        ] {
            assert!(is_script_safe(text), "{name} contains </script or <!--");
        }
        assert!(THREE_JS.contains("REVISION") && THREE_JS.contains("OrbitControls"));
        assert!(THREE_JS.starts_with("var ") || THREE_JS.starts_with("/*"), "a bundle, not a stub");
        assert!(THREE_LICENSE.contains("MIT License") && THREE_LICENSE.contains("three.js authors"));
    }

    #[test]
    fn template_has_every_marker_filled_once() {
        for marker in [
            "title",
            "version",
            "three_version",
            "style",
            "body_attrs",
            "live_panel",
            "model",
            "three",
            "three_license",
            "app",
        ] {
            assert!(TEMPLATE.contains(&format!("{{{{{marker}}}}}")), "template lacks {{{{{marker}}}}}");
        }
        let page = render_page("T <1>", r#"{"x":"{{app}}"}"#, PageMode::Static);
        let in_assets: usize = [APP, THREE_JS, STYLE].iter().map(|a| a.matches("{{").count()).sum();
        assert_eq!(
            page.matches("{{").count(),
            1 + in_assets,
            "markers filled; inserted text is not re-scanned"
        );
        assert!(page.contains(r#"{"x":"{{app}}"}"#));
        assert!(page.contains("<title>T &lt;1&gt;</title>"));
        let live = render_page("T", "{}", PageMode::Live { api_base: "/api/\"v1\"", fixed_title: false });
        let in_live: usize = in_assets + LIVE_PANEL.matches("{{").count();
        assert_eq!(live.matches("{{").count(), in_live);
        assert!(live.contains(
            r#"<body data-ready="0" data-webgl="unknown" data-live="1" data-live-api="/api/&quot;v1&quot;">"#
        ));
        // The markup before the scripts (the app itself names the live markers).
        let markup = |p: &str| p[..p.find("<script").expect("scripts")].to_owned();
        assert!(!markup(&page).contains("data-live") && !markup(&page).contains(r#"id="live-progress""#));
        assert!(
            markup(&live).contains(r#"id="live-progress""#) && markup(&live).contains(r#"id="query-form""#)
        );
        assert_eq!(
            fill("a {{b}} {{c}} {{", |n| (n == "b").then(|| "B{{c}}".to_owned())),
            "a B{{c}} {{c}} {{"
        );
    }
}
