//! What helps an evaluator through a day of labeling (issue 20): flags for the researcher,
//! the study's guidelines, and the item list with the next item not done.

use http::StatusCode;

use crate::labeling::{Bench, save_form};

/// Issue 20, 9: an evaluator flags an item with a note, apart from any label; the item shows
/// it back to them, the researcher finds it on the study page and in the adjudication view,
/// and removing it removes it everywhere. Only an evaluator with the item in their queue can.
#[tokio::test]
async fn a_flag_with_a_note_reaches_the_researcher() {
    let bench = Bench::new().await;
    let study = bench.study;
    let (eva, csrf) = bench.login("eva").await;
    let flag = |csrf: &str, position: i64, flagged: bool, note: &str| {
        let note: String = form_urlencoded::byte_serialize(note.as_bytes()).collect();
        format!("csrf={csrf}&study={study}&position={position}&flagged={flagged}&note={note}")
    };
    let note = "the customer's question <is> cut off";
    let saved = bench.post("/api/flag_item", Some(&eva), &flag(&csrf, 3, true, note)).await;
    assert_eq!(saved.status, StatusCode::OK, "{}", saved.body);
    let item = bench.post("/api/item", Some(&eva), &format!("study={study}&position=3")).await;
    let item: serde_json::Value = serde_json::from_str(&item.body).unwrap();
    assert_eq!(item["flag"], note);
    assert!(item["labels"].as_array().unwrap().iter().all(|l| l["label"].is_null()), "no label");

    let (rhea, rhea_csrf) = bench.login("rhea").await;
    let page = bench.get(&format!("/studies/{study}"), Some(&rhea)).await;
    assert!(page.body.contains("the customer's question &lt;is&gt; cut off"), "{}", page.body);
    assert!(page.body.contains(&format!("/studies/{study}/adjudicate/3")));
    let view = bench.get(&format!("/studies/{study}/adjudicate/3"), Some(&rhea)).await;
    assert!(view.body.contains("Flagged by eva"), "{}", view.body);
    // Researchers do not flag; a second evaluator cannot reach items outside the overlap.
    let refused = bench.post("/api/flag_item", Some(&rhea), &flag(&rhea_csrf, 3, true, "x")).await;
    assert_eq!(refused.status, StatusCode::FORBIDDEN);
    let overlap = bench.overlap_positions().await;
    let outside = (0..40).find(|p| !overlap.contains(p)).unwrap();
    let (sam, sam_csrf) = bench.login("sam").await;
    let answer =
        bench.post("/api/flag_item", Some(&sam), &flag(&sam_csrf, outside, true, "")).await;
    assert_eq!(answer.status, StatusCode::NOT_FOUND);
    let long = "x".repeat(2001);
    let answer = bench.post("/api/flag_item", Some(&eva), &flag(&csrf, 3, true, &long)).await;
    assert_eq!(answer.status, StatusCode::BAD_REQUEST);

    let removed = bench.post("/api/flag_item", Some(&eva), &flag(&csrf, 3, false, "")).await;
    assert_eq!(removed.status, StatusCode::OK, "{}", removed.body);
    let page = bench.get(&format!("/studies/{study}"), Some(&rhea)).await;
    assert!(page.body.contains("No evaluator has flagged an item"));
}

/// Issue 20, 10: a study's guidelines reach its evaluators as sanitised HTML — the paper's by
/// default, the researcher's own once written on the study page — and open by themselves until
/// the evaluator has started on the study.
#[tokio::test]
async fn guidelines_reach_evaluators_sanitised_and_open_on_first_entry() {
    let bench = Bench::new().await;
    let study = bench.study;
    let (eva, csrf) = bench.login("eva").await;
    let item = |cookie: String| {
        let bench = &bench;
        async move {
            let answer =
                bench.post("/api/item", Some(&cookie), &format!("study={study}&position=0")).await;
            serde_json::from_str::<serde_json::Value>(&answer.body).unwrap()
        }
    };
    let first = item(eva.clone()).await;
    assert_eq!(first["first_entry"], true);
    let html = first["guidelines_html"].as_str().unwrap();
    assert!(html.contains("<td>copied from empty database cell</td>"), "{html}");
    let saved = bench
        .post("/api/save_label", Some(&eva), &save_form(&csrf, study, 0, 1, "g-1", 1, "correct"))
        .await;
    assert_eq!(saved.status, StatusCode::OK, "{}", saved.body);
    assert_eq!(item(eva.clone()).await["first_entry"], false, "started");

    let (rhea, rhea_csrf) = bench.login("rhea").await;
    let set = |csrf: &str, text: &str| {
        let text: String = form_urlencoded::byte_serialize(text.as_bytes()).collect();
        format!("csrf={csrf}&study={study}&instructions={text}")
    };
    let own =
        "**Be strict** about prices.\n\n<script>alert(1)</script>\n\nSee [x](javascript:alert(1)).";
    let answer = bench.post("/api/set_instructions", Some(&rhea), &set(&rhea_csrf, own)).await;
    assert_eq!(answer.status, StatusCode::OK, "{}", answer.body);
    let html = item(eva.clone()).await["guidelines_html"].as_str().unwrap().to_owned();
    assert!(html.contains("<strong>Be strict</strong>"), "{html}");
    assert!(
        html.contains("&lt;script&gt;")
            && !html.contains("<script")
            && !html.contains("href=\"javascript"),
        "{html}"
    );
    let page = bench.get(&format!("/studies/{study}"), Some(&rhea)).await;
    assert!(
        page.body.contains("This study&#x27;s own guidelines")
            || page.body.contains("This study's own guidelines")
    );

    let refused = bench.post("/api/set_instructions", Some(&eva), &set(&csrf, "mine")).await;
    assert_eq!(refused.status, StatusCode::FORBIDDEN);
    let long = "x".repeat(20_001);
    let answer = bench.post("/api/set_instructions", Some(&rhea), &set(&rhea_csrf, &long)).await;
    assert_eq!(answer.status, StatusCode::BAD_REQUEST);
    let control =
        bench.post("/api/set_instructions", Some(&rhea), &set(&rhea_csrf, "a\u{7}b")).await;
    assert_eq!(control.status, StatusCode::BAD_REQUEST);
    let answer = bench.post("/api/set_instructions", Some(&rhea), &set(&rhea_csrf, "  ")).await;
    assert_eq!(answer.status, StatusCode::OK);
    let html = item(eva).await["guidelines_html"].as_str().unwrap().to_owned();
    assert!(html.contains("copied from empty database cell"), "back to the paper's");
}

/// Issue 20, 8: the evaluator's item list says which items are done, partly labelled or not
/// started and which they flagged, filters by state, and the item screen knows the next item
/// not done (wrapping round); a second evaluator's list is their overlap subset.
#[tokio::test]
async fn the_item_list_shows_each_items_state_and_the_next_one_not_done() {
    let bench = Bench::new().await;
    let study = bench.study;
    let (eva, csrf) = bench.login("eva").await;
    for display in 1..=3 {
        let form = save_form(&csrf, study, 0, display, &format!("q-{display}"), 1, "correct");
        assert_eq!(bench.post("/api/save_label", Some(&eva), &form).await.status, StatusCode::OK);
    }
    let form = save_form(&csrf, study, 1, 1, "q-partial", 1, "correct");
    assert_eq!(bench.post("/api/save_label", Some(&eva), &form).await.status, StatusCode::OK);
    let flag = format!("csrf={csrf}&study={study}&position=2&flagged=true&note=");
    assert_eq!(bench.post("/api/flag_item", Some(&eva), &flag).await.status, StatusCode::OK);

    let list = bench.post("/api/queue", Some(&eva), &format!("study={study}")).await;
    assert_eq!(list.status, StatusCode::OK, "{}", list.body);
    let list: serde_json::Value = serde_json::from_str(&list.body).unwrap();
    let items = list["items"].as_array().unwrap();
    assert_eq!(items.len(), 40);
    let state = |k: usize| (items[k]["state"].as_str().unwrap(), items[k]["flagged"].as_bool());
    assert_eq!(
        [state(0), state(1), state(2)],
        [("done", Some(false)), ("partial", Some(false)), ("empty", Some(true))]
    );
    let page = bench.get(&format!("/studies/{study}/queue?show=partial"), Some(&eva)).await;
    assert_eq!(page.status, StatusCode::OK);
    assert!(
        page.body.contains(r#"data-position="1""#) && !page.body.contains(r#"data-position="0""#)
    );
    assert!(page.body.contains("Partly labelled (1)") && page.body.contains("Not done (39)"));

    let next_open = |position: i64| {
        let (bench, eva) = (&bench, eva.clone());
        async move {
            let form = format!("study={study}&position={position}");
            let item = bench.post("/api/item", Some(&eva), &form).await;
            serde_json::from_str::<serde_json::Value>(&item.body).unwrap()["next_open"].clone()
        }
    };
    assert_eq!(next_open(0).await, 1);
    assert_eq!(next_open(1).await, 2, "itself does not count");
    assert_eq!(next_open(39).await, 1, "wraps round, skipping the done item 0");

    let (sam, _) = bench.login("sam").await;
    let list = bench.post("/api/queue", Some(&sam), &format!("study={study}")).await;
    let list: serde_json::Value = serde_json::from_str(&list.body).unwrap();
    let positions: Vec<i64> =
        list["items"].as_array().unwrap().iter().map(|i| i["position"].as_i64().unwrap()).collect();
    assert_eq!(positions, bench.overlap_positions().await);
}

/// Issue 20, 15: before the bundle has hydrated the page, the controls are disabled and the
/// page says it is getting ready, so no press or keystroke is taken that cannot be saved.
#[tokio::test]
async fn the_item_page_says_it_is_getting_ready_until_it_is_live() {
    let bench = Bench::new().await;
    let (eva, _) = bench.login("eva").await;
    let page = bench.get(&format!("/studies/{}/items/0", bench.study), Some(&eva)).await;
    assert_eq!(page.status, StatusCode::OK);
    let html = &page.body;
    let ready = html.find(r#"id="getting-ready""#).expect("the getting-ready note");
    let tag = &html[html[..ready].rfind('<').unwrap()..ready + html[ready..].find('>').unwrap()];
    assert!(!tag.contains("hidden"), "shown while the page is not live: {tag}");
    for control in [r#"data-label="correct""#, r#"type="radio""#, "<textarea"] {
        let at = html.find(control).unwrap_or_else(|| panic!("{control} missing"));
        let start = html[..at].rfind('<').unwrap();
        let end = at + html[at..].find('>').unwrap();
        assert!(html[start..end].contains("disabled"), "{control} is live before hydration");
    }
}

/// Issue 20, 14 (WCAG 2.1.4): an evaluator switches the one-key shortcuts off or gives a
/// command another key; a map with a clash or a reserved key is refused in one sentence and
/// nothing is stored; the item screen carries the evaluator's own map; reset restores the
/// defaults. One evaluator's map is not another's.
#[tokio::test]
async fn each_evaluator_remaps_or_switches_off_their_shortcuts() {
    let bench = Bench::new().await;
    let study = bench.study;
    let (eva, csrf) = bench.login("eva").await;
    let keys = |changes: &[(usize, &str)]| {
        let mut keys: Vec<String> = app::pages::item::keymap::KeyMap::default().keys;
        for (i, k) in changes {
            keys[*i] = (*k).to_owned();
        }
        keys.iter()
            .enumerate()
            .map(|(i, k)| {
                let k: String = form_urlencoded::byte_serialize(k.as_bytes()).collect();
                format!("&keys%5B{i}%5D={k}")
            })
            .collect::<String>()
    };
    let item_keys = |cookie: String| {
        let bench = &bench;
        async move {
            let form = format!("study={study}&position=0");
            let item = bench.post("/api/item", Some(&cookie), &form).await;
            let item: serde_json::Value = serde_json::from_str(&item.body).unwrap();
            item["keys"].clone()
        }
    };
    assert_eq!(item_keys(eva.clone()).await["keys"][0], "c", "the defaults first");

    let clash = bench
        .post(
            "/api/save_shortcuts",
            Some(&eva),
            &format!("csrf={csrf}&enabled=on{}", keys(&[(0, "i")])),
        )
        .await;
    assert_eq!(clash.status, StatusCode::BAD_REQUEST);
    assert!(clash.body.contains("“i” is given to both"), "{}", clash.body);
    let reserved = bench
        .post(
            "/api/save_shortcuts",
            Some(&eva),
            &format!("csrf={csrf}&enabled=on{}", keys(&[(0, "2")])),
        )
        .await;
    assert!(reserved.body.contains("keeps its own meaning"), "{}", reserved.body);
    assert_eq!(item_keys(eva.clone()).await["keys"][0], "c", "nothing stored");

    let saved = bench
        .post(
            "/api/save_shortcuts",
            Some(&eva),
            &format!("csrf={csrf}&enabled=on{}", keys(&[(0, "k"), (7, "alt+n")])),
        )
        .await;
    assert_eq!(saved.status, StatusCode::OK, "{}", saved.body);
    let map = item_keys(eva.clone()).await;
    assert_eq!((map["enabled"].as_bool(), map["keys"][0].as_str()), (Some(true), Some("k")));
    assert_eq!(map["keys"][7], "Alt+n");
    let page = bench.get(&format!("/studies/{study}/items/0"), Some(&eva)).await;
    assert!(page.body.contains("<kbd>k</kbd>"), "the screen lists the evaluator's keys");

    let (sam, _) = bench.login("sam").await;
    let theirs = bench.post("/api/shortcuts", Some(&sam), "").await;
    assert!(theirs.body.contains(r#""keys":["c""#), "{}", theirs.body);

    let off =
        bench.post("/api/save_shortcuts", Some(&eva), &format!("csrf={csrf}{}", keys(&[]))).await;
    assert_eq!(off.status, StatusCode::OK, "{}", off.body);
    assert_eq!(item_keys(eva.clone()).await["enabled"], false);
    let page = bench.get(&format!("/studies/{study}/items/0"), Some(&eva)).await;
    assert!(page.body.contains("Shortcuts are off"), "{}", page.body);

    let reset = bench
        .post(
            "/api/save_shortcuts",
            Some(&eva),
            &format!("csrf={csrf}&reset=1{}", keys(&[(0, "")])),
        )
        .await;
    assert_eq!(reset.status, StatusCode::OK, "{}", reset.body);
    assert_eq!(
        item_keys(eva).await,
        serde_json::json!({"enabled": true, "keys": ["c","i","u","a","m","z","f","n","p","N","l","?"]})
    );
}

/// Issue 21, 7: a study is renamed (not onto another's name); its error categories are edited
/// until the first label — the evaluators' screen offers the new ones — and refused after it.
#[tokio::test]
async fn a_study_is_renamed_and_its_categories_edited_until_labeling_starts() {
    let bench = Bench::new().await;
    let study = bench.study;
    let (rhea, csrf) = bench.login("rhea").await;
    let rename = |name: &str| format!("csrf={csrf}&study={study}&name={name}");
    let answer = bench.post("/api/rename_study", Some(&rhea), &rename("pilot+2")).await;
    assert_eq!(answer.status, StatusCode::OK, "{}", answer.body);
    let page = bench.get(&format!("/studies/{study}"), Some(&rhea)).await;
    assert!(page.body.contains("<h1>pilot 2</h1>"), "{}", page.body);
    let empty = bench.post("/api/rename_study", Some(&rhea), &rename("+")).await;
    assert_eq!(empty.status, StatusCode::BAD_REQUEST);

    let categories = |text: &str| {
        let text: String = form_urlencoded::byte_serialize(text.as_bytes()).collect();
        format!("csrf={csrf}&study={study}&categories={text}")
    };
    let twice = bench.post("/api/set_categories", Some(&rhea), &categories("a\nA")).await;
    assert!(twice.body.contains("listed twice"), "{}", twice.body);
    let set = bench
        .post("/api/set_categories", Some(&rhea), &categories("Wrong camera\nWrong value"))
        .await;
    assert_eq!(set.status, StatusCode::OK, "{}", set.body);
    let (eva, eva_csrf) = bench.login("eva").await;
    let item = bench.post("/api/item", Some(&eva), &format!("study={study}&position=0")).await;
    let item: serde_json::Value = serde_json::from_str(&item.body).unwrap();
    assert_eq!(item["categories"], serde_json::json!(["wrong_camera", "wrong_value"]));

    let form = format!(
        "{}&category=wrong_value",
        save_form(&eva_csrf, study, 0, 1, "first", 1, "incorrect")
    );
    assert_eq!(bench.post("/api/save_label", Some(&eva), &form).await.status, StatusCode::OK);
    let fixed = bench.post("/api/set_categories", Some(&rhea), &categories("other")).await;
    assert_eq!(fixed.status, StatusCode::BAD_REQUEST);
    assert!(fixed.body.contains("fixed once labeling has started"), "{}", fixed.body);
    let page = bench.get(&format!("/studies/{study}"), Some(&rhea)).await;
    assert!(page.body.contains("categories-fixed"), "{}", page.body);
}
