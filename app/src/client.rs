//! The few browser facilities the labeling screen and the live shop need (a clock, unique
//! ids, focus, scrolling a box to its end), with server-side stand-ins so components compile
//! and render for `ssr` too: these are only called from event handlers and effects, which
//! never run on the server.

/// Milliseconds on the page's monotonic clock (0 on the server).
pub fn now_ms() -> f64 {
    #[cfg(feature = "hydrate")]
    {
        if let Some(performance) = web_sys::window().and_then(|w| w.performance()) {
            return performance.now();
        }
    }
    0.0
}

/// Runs `work` once the next frame is painted (a frame, then a task), so requests that can wait
/// — the time on the item just left, the items fetched ahead — never delay the screen that the
/// key press asked for. Nothing runs on the server.
pub fn after_paint(work: impl FnOnce() + 'static) {
    #[cfg(feature = "hydrate")]
    leptos::prelude::request_animation_frame(move || {
        leptos::prelude::set_timeout(work, std::time::Duration::ZERO)
    });
    #[cfg(not(feature = "hydrate"))]
    drop(work);
}

/// Whether the page is in a background tab (nothing to refresh for nobody).
pub fn hidden() -> bool {
    #[cfg(feature = "hydrate")]
    {
        if let Some(document) = web_sys::window().and_then(|w| w.document()) {
            return document.hidden();
        }
    }
    false
}

/// The local time of day as `14:05:09`, for "checked at" notes.
pub fn clock_now() -> String {
    #[cfg(feature = "hydrate")]
    {
        let now = web_sys::js_sys::Date::new_0();
        format!("{:02}:{:02}:{:02}", now.get_hours(), now.get_minutes(), now.get_seconds())
    }
    #[cfg(not(feature = "hydrate"))]
    String::new()
}

/// A fresh random id (UUID v4) for one label change, so a retried submit is recognised.
pub fn random_id() -> String {
    #[cfg(feature = "hydrate")]
    {
        if let Some(crypto) = web_sys::window().and_then(|w| w.crypto().ok()) {
            return crypto.random_uuid();
        }
    }
    format!("fallback-{}", now_ms())
}

/// Moves keyboard focus to the element with `id`, if there is one.
pub fn focus(id: &str) {
    #[cfg(feature = "hydrate")]
    {
        use wasm_bindgen::JsCast;
        if let Some(element) = web_sys::window()
            .and_then(|w| w.document())
            .and_then(|d| d.get_element_by_id(id))
            .and_then(|e| e.dyn_into::<web_sys::HtmlElement>().ok())
        {
            let _ = element.focus();
        }
    }
    #[cfg(not(feature = "hydrate"))]
    let _ = id;
}

/// Clicks the element with `id`, if there is one (a shortcut for an on-screen button).
pub fn click(id: &str) {
    #[cfg(feature = "hydrate")]
    {
        use wasm_bindgen::JsCast;
        if let Some(element) = web_sys::window()
            .and_then(|w| w.document())
            .and_then(|d| d.get_element_by_id(id))
            .and_then(|e| e.dyn_into::<web_sys::HtmlElement>().ok())
        {
            element.click();
        }
    }
    #[cfg(not(feature = "hydrate"))]
    let _ = id;
}

/// Scrolls the element with `id` to the end of its content, if there is one (the live shop's
/// transcript after a turn, as a chat shows its newest message).
pub fn scroll_to_end(id: &str) {
    #[cfg(feature = "hydrate")]
    if let Some(element) =
        web_sys::window().and_then(|w| w.document()).and_then(|d| d.get_element_by_id(id))
    {
        element.set_scroll_top(element.scroll_height());
    }
    #[cfg(not(feature = "hydrate"))]
    let _ = id;
}

/// Puts `text` on the clipboard (the results page's "Copy" buttons).
pub fn copy_text(text: &str) {
    #[cfg(feature = "hydrate")]
    if let Some(window) = web_sys::window() {
        let _ = window.navigator().clipboard().write_text(text);
    }
    #[cfg(not(feature = "hydrate"))]
    let _ = text;
}

/// Moves keyboard focus to the element with `id` unless the focus is already inside it (a
/// click on a card's button or comment box keeps its focus there).
pub fn focus_unless_within(id: &str) {
    #[cfg(feature = "hydrate")]
    {
        let document = web_sys::window().and_then(|w| w.document());
        let element = document.as_ref().and_then(|d| d.get_element_by_id(id));
        let active = document.as_ref().and_then(|d| d.active_element());
        if let (Some(element), Some(active)) = (&element, &active)
            && element.contains(Some(active))
        {
            return;
        }
    }
    focus(id);
}

/// Whether a key event comes from a field that takes typed text (a text box, a text area, a
/// list box, an editable region), where letters are text, not shortcuts. Radio buttons,
/// check boxes and buttons take no text: a shortcut pressed after clicking one still works.
pub fn typing_in_field(event: &leptos::web_sys::KeyboardEvent) -> bool {
    use leptos::wasm_bindgen::JsCast;
    let Some(element) =
        event.target().and_then(|t| t.dyn_into::<leptos::web_sys::HtmlElement>().ok())
    else {
        return false;
    };
    match element.tag_name().as_str() {
        "TEXTAREA" | "SELECT" => true,
        "INPUT" => {
            let kind = element.get_attribute("type").unwrap_or_default().to_ascii_lowercase();
            takes_text(&kind)
        }
        _ => element.is_content_editable(),
    }
}

/// Whether an `<input type=kind>` takes typed text (an absent or unknown type is text).
pub fn takes_text(kind: &str) -> bool {
    !matches!(
        kind,
        "radio" | "checkbox" | "button" | "submit" | "reset" | "image" | "range" | "color" | "file"
    )
}

/// Saves `text` as a file named `name` (the browser's download), e.g. an exported transcript.
pub fn save_text(name: &str, mime: &str, text: &str) {
    #[cfg(feature = "hydrate")]
    {
        use wasm_bindgen::JsCast;
        let encoded: String = web_sys::js_sys::encode_uri_component(text).into();
        let link = web_sys::window()
            .and_then(|w| w.document())
            .and_then(|d| d.create_element("a").ok())
            .and_then(|e| e.dyn_into::<web_sys::HtmlAnchorElement>().ok());
        if let Some(link) = link {
            link.set_href(&format!("data:{mime};charset=utf-8,{encoded}"));
            link.set_download(name);
            link.click();
        }
    }
    #[cfg(not(feature = "hydrate"))]
    let _ = (name, mime, text);
}
