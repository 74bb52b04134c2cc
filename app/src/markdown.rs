//! A study's guidelines, written by a researcher in Markdown, as HTML for evaluators (server
//! only). Raw HTML in the source is shown as text, and links or images whose address is not
//! http(s), a site path or a fragment lose it, so no guideline can run script in an
//! evaluator's browser.

use pulldown_cmark::{CowStr, Event, Options, Parser, Tag, html};

fn safe_address(url: &str) -> bool {
    let url = url.trim().to_ascii_lowercase();
    url.starts_with("https://")
        || url.starts_with("http://")
        || url.starts_with('#')
        || (url.starts_with('/') && !url.starts_with("//"))
}

/// Renders `markdown` (CommonMark with tables) as sanitised HTML.
pub fn to_html(markdown: &str) -> String {
    let events = Parser::new_ext(markdown, Options::ENABLE_TABLES).map(|event| match event {
        Event::Html(text) | Event::InlineHtml(text) => Event::Text(text),
        Event::Start(Tag::Link { link_type, dest_url, title, id }) => {
            let dest_url = if safe_address(&dest_url) { dest_url } else { CowStr::from("") };
            Event::Start(Tag::Link { link_type, dest_url, title, id })
        }
        Event::Start(Tag::Image { link_type, dest_url, title, id }) => {
            let dest_url = if safe_address(&dest_url) { dest_url } else { CowStr::from("") };
            Event::Start(Tag::Image { link_type, dest_url, title, id })
        }
        other => other,
    });
    let mut out = String::with_capacity(markdown.len() * 3 / 2);
    html::push_html(&mut out, events);
    out
}

#[cfg(test)]
mod tests {
    use super::to_html;

    #[track_caller]
    fn check(markdown: &str, html: &str) {
        assert_eq!(to_html(markdown).trim_end(), html, "{markdown:?}");
    }

    #[test]
    fn guidelines_render_without_running_anything() {
        check("**correct** when", "<p><strong>correct</strong> when</p>");
        check("<script>alert(1)</script>", "&lt;script&gt;alert(1)&lt;/script&gt;");
        check("a <img src=x onerror=alert(1)> b", "<p>a &lt;img src=x onerror=alert(1)&gt; b</p>");
        check("[x](javascript:alert(1))", "<p><a href=\"\">x</a></p>");
        check("[paper](https://doi.org/x)", "<p><a href=\"https://doi.org/x\">paper</a></p>");
        check("[home](/)", "<p><a href=\"/\">home</a></p>");
        check("![i](data:image/png;base64,AA)", "<p><img src=\"\" alt=\"i\" /></p>");
        assert!(to_html("| a |\n|---|\n| b |").contains("<table>"));
    }
}
