//! "SVG" and "PNG" under a chart: the chart as its own file, drawn in the browser. The SVG is
//! the element as the page shows it (it carries its own style); the PNG is that SVG drawn at
//! twice its size on a white canvas.

use leptos::prelude::*;

/// The two download buttons of the chart inside the element with id `figure`, saved as
/// `file.svg` / `file.png`.
#[component]
pub fn Downloads(figure: String, file: String) -> impl IntoView {
    let (svg_figure, svg_file) = (figure.clone(), file.clone());
    view! {
        <span class="downloads">
            "Download "
            <button type="button" class="quiet" data-download="svg" on:click=move |_| save(&svg_figure, &svg_file, false)>"SVG"</button>
            <button type="button" class="quiet" data-download="png" on:click=move |_| save(&figure, &file, true)>"PNG"</button>
        </span>
    }
}

fn save(figure: &str, file: &str, png: bool) {
    #[cfg(feature = "hydrate")]
    let _ = browser::save(figure, file, png);
    #[cfg(not(feature = "hydrate"))]
    let _ = (figure, file, png);
}

#[cfg(feature = "hydrate")]
mod browser {
    use wasm_bindgen::JsCast;
    use wasm_bindgen::closure::Closure;
    use web_sys::{CanvasRenderingContext2d, Document, HtmlAnchorElement, HtmlCanvasElement};

    pub fn save(figure: &str, file: &str, png: bool) -> Option<()> {
        let document = web_sys::window()?.document()?;
        let svg = document.query_selector(&format!("#{figure} svg")).ok()??;
        let text = web_sys::XmlSerializer::new().ok()?.serialize_to_string(&svg).ok()?;
        let encoded: String = web_sys::js_sys::encode_uri_component(&text).into();
        let data = format!("data:image/svg+xml;charset=utf-8,{encoded}");
        if !png {
            return download(&document, &data, &format!("{file}.svg"));
        }
        let number = |name: &str| svg.get_attribute(name)?.parse::<f64>().ok();
        let (width, height) = (number("width")?, number("height")?);
        let image = web_sys::HtmlImageElement::new().ok()?;
        let (drawn, name) = (image.clone(), format!("{file}.png"));
        let onload = Closure::once_into_js(move || {
            let _ = draw(&document, &drawn, width, height, &name);
        });
        image.set_onload(Some(onload.unchecked_ref()));
        image.set_src(&data);
        Some(())
    }

    fn draw(
        document: &Document,
        image: &web_sys::HtmlImageElement,
        width: f64,
        height: f64,
        name: &str,
    ) -> Option<()> {
        let canvas: HtmlCanvasElement = document.create_element("canvas").ok()?.dyn_into().ok()?;
        canvas.set_width((width * 2.0).ceil() as u32);
        canvas.set_height((height * 2.0).ceil() as u32);
        let context: CanvasRenderingContext2d = canvas.get_context("2d").ok()??.dyn_into().ok()?;
        context.set_fill_style_str("#ffffff");
        context.fill_rect(0.0, 0.0, width * 2.0, height * 2.0);
        context.scale(2.0, 2.0).ok()?;
        context.draw_image_with_html_image_element(image, 0.0, 0.0).ok()?;
        download(document, &canvas.to_data_url_with_type("image/png").ok()?, name)
    }

    fn download(document: &Document, href: &str, name: &str) -> Option<()> {
        let link: HtmlAnchorElement = document.create_element("a").ok()?.dyn_into().ok()?;
        link.set_href(href);
        link.set_download(name);
        link.click();
        Some(())
    }
}
