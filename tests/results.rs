//! Results and exports: the labels CSV round trip (commas, quotes and newlines in comments),
//! the wide overlap CSV, the statistics JSON, and that the results page and
//! `shopkeeper stats --labels` on the exported file give the same numbers.

use http::StatusCode;
use learn::stats::LabelSet;

use crate::labeling::{Bench, save_form};

const COMMENT: &str = "says \"$499\", not $449;\nwrong price";

/// Eva labels every output of items 0–9, Sam the overlap items among them; they disagree on
/// one unit. Returns the bench and the researcher's cookie.
async fn labelled() -> (Bench, String) {
    let bench = Bench::new().await;
    let study = bench.study;
    let overlap = bench.overlap_positions().await;
    for (name, positions) in [("eva", (0..10).collect::<Vec<i64>>()), ("sam", overlap.clone())] {
        let (cookie, csrf) = bench.login(name).await;
        for &position in &positions {
            for display in 1..=3 {
                let label =
                    if (position + display as i64) % 3 == 0 { "incorrect" } else { "correct" };
                let label = if name == "sam" && position == overlap[0] && display == 1 {
                    "cannot_judge"
                } else {
                    label
                };
                let mut form = save_form(
                    &csrf,
                    study,
                    position,
                    display,
                    &format!("{name}-{position}-{display}"),
                    1,
                    label,
                );
                if label == "incorrect" {
                    let comment: String =
                        form_urlencoded::byte_serialize(COMMENT.as_bytes()).collect();
                    form = form.replace(
                        "&comment=",
                        &format!("&category=incorrect_information&comment={comment}"),
                    );
                }
                let saved = bench.post("/api/save_label", Some(&cookie), &form).await;
                assert_eq!(saved.status, StatusCode::OK, "{}", saved.body);
            }
        }
    }
    let (researcher, _) = bench.login("rhea").await;
    (bench, researcher)
}

#[tokio::test]
async fn exported_labels_round_trip_and_match_the_page() {
    let (bench, rhea) = labelled().await;
    let export =
        bench.get(&format!("/studies/{}/export/labels.csv", bench.study), Some(&rhea)).await;
    assert_eq!(export.status, StatusCode::OK, "{}", export.body);
    let mut reader = csv::Reader::from_reader(export.body.as_bytes());
    let header: Vec<String> = reader.headers().unwrap().iter().map(str::to_owned).collect();
    assert_eq!(header, server::export::LABEL_COLUMNS);
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    let overlap = bench.overlap_positions().await.len();
    assert_eq!(rows.len(), 30 + 3 * overlap, "eva's 10 items and sam's overlap items");
    let comments: Vec<&str> = rows.iter().map(|r| &r[11]).filter(|c| !c.is_empty()).collect();
    assert!(!comments.is_empty());
    assert!(comments.iter().all(|c| *c == COMMENT), "comments survive quoting: {comments:?}");
    assert!(rows.iter().all(|r| ["proposed", "baseline", "coreqa"].contains(&&r[6])), "unblinded");

    let from_file =
        LabelSet::from_csv_str(&export.body, std::path::Path::new("labels.csv")).unwrap();
    let cli = learn::stats::analyse(&from_file, None).unwrap();
    let page = bench.post("/api/results", Some(&rhea), &format!("study={}", bench.study)).await;
    assert_eq!(page.status, StatusCode::OK, "{}", page.body);
    let page: serde_json::Value = serde_json::from_str(&page.body).unwrap();
    assert_eq!(page["evaluator"], "eva");
    for row in &cli.rates {
        let shown = page["rates"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["system"] == row.system.as_str() && r["subset"] == row.subset.name())
            .unwrap_or_else(|| panic!("{} {:?} missing from the page", row.system, row.subset));
        assert_eq!(
            (shown["correct"].as_u64(), shown["judged"].as_u64()),
            (Some(row.correct), Some(row.judged))
        );
    }
    let json = bench.get(&format!("/studies/{}/export/stats.json", bench.study), Some(&rhea)).await;
    // Compared as text: serde_json's default float parsing is not exactly round-trip.
    assert_eq!(
        json.body,
        serde_json::to_string_pretty(&cli).unwrap(),
        "the JSON export is `stats --json`"
    );
    // Table 4 and the tests as Markdown and LaTeX carry the page's numbers (issue 21, 10).
    let text = |id: &str| -> String {
        let copies = page["as_text"].as_array().unwrap();
        let copy = copies.iter().find(|c| c["id"] == id).unwrap_or_else(|| panic!("{id}"));
        copy["text"].as_str().unwrap().to_owned()
    };
    let (markdown, latex) = (text("table4-markdown"), text("table4-latex"));
    for row in &cli.rates {
        let cell = format!("({}/{})", row.correct, row.judged);
        assert!(markdown.contains(&cell) && latex.contains(&cell), "{cell} in {markdown}\n{latex}");
    }
    for test in page["tests"].as_array().unwrap() {
        let holm = test["p_holm"].as_str().unwrap();
        assert!(text("tests-markdown").contains(holm), "{holm}");
    }
    assert!(latex.contains("\\toprule") && text("tests-latex").contains("$\\chi^2$"));
    // One p-value style everywhere (issue 21, 10): APA, three decimals, no leading zero.
    let apa = |p: &str| {
        p == "–"
            || p == "p < .001"
            || p == "p > .999"
            || (p.len() == 8
                && p.starts_with("p = .")
                && p[5..].chars().all(|c| c.is_ascii_digit()))
    };
    for test in page["tests"].as_array().unwrap() {
        let holm = test["p_holm"].as_str().unwrap();
        assert!(apa(holm), "Holm p {holm:?}");
        let mcnemar = test["mcnemar"].as_str().unwrap();
        let exact = mcnemar.rsplit("exact ").next().unwrap();
        assert!(mcnemar == "–" || apa(exact), "McNemar {mcnemar:?}");
    }
    let kappa = &page["agreement"][0];
    assert_eq!(kappa["pair"], "eva – sam");
    // Issue 21, 12: the methods paragraph carries the page's people, subset and κ.
    let methods = text("methods");
    let overlap = bench.overlap_positions().await.len();
    for part in [
        "eva labelled every item.".to_owned(),
        format!("sam labelled the overlap subset of {overlap} items"),
        format!("was Cohen's {}", kappa["kappa"].as_str().unwrap()),
    ] {
        assert!(methods.contains(&part), "{part:?} not in {methods}");
    }
    assert!(!page["disagreements"].as_array().unwrap().is_empty());
}

/// `name` labels every output of the items at `positions` correct.
async fn label_correct(bench: &Bench, name: &str, positions: &[i64]) {
    let (cookie, csrf) = bench.login(name).await;
    for &position in positions {
        for display in 1..=3 {
            let client = format!("{name}-{position}-{display}");
            let form = save_form(&csrf, bench.study, position, display, &client, 1, "correct");
            let saved = bench.post("/api/save_label", Some(&cookie), &form).await;
            assert_eq!(saved.status, StatusCode::OK, "{}", saved.body);
        }
    }
}

/// Issue 21, 1: a second evaluator with more label rows (4 overlap items × 3) than the primary
/// (1 item × 3) does not take over Table 4: the page and `stats.json` show the assigned primary
/// evaluator's labels and say how far they are; asking for the second evaluator still works.
#[tokio::test]
async fn table_4_defaults_to_the_assigned_primary_evaluator() {
    let bench = Bench::new().await;
    let overlap = bench.overlap_positions().await;
    assert!(overlap.len() >= 2, "{overlap:?}");
    label_correct(&bench, "eva", &overlap[..1]).await;
    label_correct(&bench, "sam", &overlap).await;
    let (rhea, _) = bench.login("rhea").await;
    let page = bench.post("/api/results", Some(&rhea), &format!("study={}", bench.study)).await;
    assert_eq!(page.status, StatusCode::OK, "{}", page.body);
    let page: serde_json::Value = serde_json::from_str(&page.body).unwrap();
    assert_eq!(page["evaluator"], "eva");
    assert_eq!(page["coverage"], "primary evaluator eva: 1 of 40 items — preliminary");
    let json = bench.get(&format!("/studies/{}/export/stats.json", bench.study), Some(&rhea)).await;
    let json: serde_json::Value = serde_json::from_str(&json.body).unwrap();
    assert_eq!(json["primary_evaluator"], "eva");
    let form = format!("study={}&evaluator=sam", bench.study);
    let page = bench.post("/api/results", Some(&rhea), &form).await;
    let page: serde_json::Value = serde_json::from_str(&page.body).unwrap();
    assert_eq!(page["evaluator"], "sam");
    let n = overlap.len();
    assert_eq!(page["coverage"], format!("second evaluator sam: {n} of {n} overlap items"));
}

/// Issue 21, 2: a study nobody has labelled says what to do next and shows the automatic
/// judge's Table 4 from the verdicts imported with it — no empty Table 4, no statistics export
/// that would answer 404.
#[tokio::test]
async fn a_study_without_labels_says_what_to_do_and_shows_the_judge() {
    let mut set = crate::labeling::evaluation_set();
    learn::judge::judge_set(&mut set).unwrap();
    let bench = Bench::with(&set, "ours").await;
    let (rhea, _) = bench.login("rhea").await;
    let page = bench.post("/api/results", Some(&rhea), &format!("study={}", bench.study)).await;
    assert_eq!(page.status, StatusCode::OK, "{}", page.body);
    let page: serde_json::Value = serde_json::from_str(&page.body).unwrap();
    assert_eq!(page["labels"], 0);
    let next = page["warnings"][0].as_str().unwrap();
    assert!(
        next.starts_with("No labels yet. Next:") && next.contains("primary evaluator"),
        "{next}"
    );
    let judge = page["judge_table"].as_array().unwrap();
    assert_eq!(judge.len(), 9, "3 systems × overall and both subsets: {judge:?}");
    let overall: Vec<u64> = judge
        .iter()
        .filter(|r| r["subset"] == "overall")
        .map(|r| r["judged"].as_u64().unwrap())
        .collect();
    let cannot = set.items.iter().flat_map(|i| &i.outputs).filter(|o| {
        o.judgement.as_ref().is_some_and(|j| j.verdict == learn::stats::Verdict::CannotJudge)
    });
    assert_eq!(overall.iter().sum::<u64>() + cannot.count() as u64, 3 * 40);
    let html = bench.get(&format!("/studies/{}/results", bench.study), Some(&rhea)).await;
    assert_eq!(html.status, StatusCode::OK);
    assert!(html.body.contains("id=\"judge-table\""), "{}", html.body);
    assert!(html.body.contains("No labels yet. Next:"));
    assert!(!html.body.contains("stats.json") && !html.body.contains("id=\"table4\""));
}

#[tokio::test]
async fn the_overlap_export_has_one_column_per_evaluator() {
    let (bench, rhea) = labelled().await;
    let export =
        bench.get(&format!("/studies/{}/export/overlap.csv", bench.study), Some(&rhea)).await;
    let mut reader = csv::Reader::from_reader(export.body.as_bytes());
    let header: Vec<String> = reader.headers().unwrap().iter().map(str::to_owned).collect();
    assert_eq!(header, ["item_id", "interaction_id", "turn", "subset", "system", "eva", "sam"]);
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    let overlap = bench.overlap_positions().await.iter().filter(|&&p| p < 10).count();
    assert_eq!(rows.len(), 3 * overlap);
    assert!(rows.iter().all(|r| !r[5].is_empty() && !r[6].is_empty()));
    assert!(rows.iter().any(|r| &r[6] == "cannot_judge"));
}

#[tokio::test]
async fn evaluators_cannot_reach_results_or_exports() {
    let (bench, _) = labelled().await;
    let (eva, _) = bench.login("eva").await;
    let study = bench.study;
    for path in ["labels.csv", "overlap.csv", "stats.json"] {
        let response = bench.get(&format!("/studies/{study}/export/{path}"), Some(&eva)).await;
        assert_eq!(response.status, StatusCode::FORBIDDEN, "{path}");
        let anonymous = bench.get(&format!("/studies/{study}/export/{path}"), None).await;
        assert_eq!(anonymous.status, StatusCode::UNAUTHORIZED, "{path}");
    }
    let page = bench.post("/api/results", Some(&eva), &format!("study={study}")).await;
    assert_eq!(page.status, StatusCode::FORBIDDEN);
    let html = bench.get(&format!("/studies/{study}/results"), Some(&eva)).await;
    assert!(html.body.contains("may not open this page"));
}

#[tokio::test]
async fn the_results_show_what_each_system_did_per_real_action() {
    let (bench, rhea) = labelled().await;
    let page = bench.post("/api/results", Some(&rhea), &format!("study={}", bench.study)).await;
    let page: serde_json::Value = serde_json::from_str(&page.body).unwrap();
    let actions = page["actions"].as_array().unwrap();
    assert_eq!(actions.len(), 3, "one heatmap per system");
    for system in actions {
        let total: u64 = system["counts"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap())
            .map(|n| n.as_u64().unwrap())
            .sum();
        assert_eq!(total, 40, "every item of the study, labelled or not");
        // Every truth is ANSWERS QUESTION ABOUT FEATURE; "answer number k for item i" is read as
        // no recognisable act.
        let row = system["actions"]
            .as_array()
            .unwrap()
            .iter()
            .position(|a| a == "ANSWERS QUESTION ABOUT FEATURE")
            .unwrap();
        assert_eq!(
            system["counts"][row]
                .as_array()
                .unwrap()
                .iter()
                .map(|n| n.as_u64().unwrap())
                .sum::<u64>(),
            40
        );
    }
}

/// Issue 21, 3: a disagreement opens an adjudication view that names each output's system
/// and shows every evaluator's label, category and comment; the researcher's decision is the
/// evaluator "adjudicated" (the primary's labels elsewhere) that the results select and
/// export, and never a rater in the agreement. Evaluators cannot reach any of it.
#[tokio::test]
async fn adjudicated_labels_are_their_own_evaluator_and_never_a_rater() {
    let (bench, _) = labelled().await;
    let study = bench.study;
    let (rhea, csrf) = bench.login("rhea").await;
    let results = |evaluator: Option<&'static str>| {
        let form = match evaluator {
            Some(e) => format!("study={study}&evaluator={e}"),
            None => format!("study={study}"),
        };
        let (bench, rhea) = (&bench, rhea.clone());
        async move {
            let page = bench.post("/api/results", Some(&rhea), &form).await;
            assert_eq!(page.status, StatusCode::OK, "{}", page.body);
            serde_json::from_str::<serde_json::Value>(&page.body).unwrap()
        }
    };
    let before = results(None).await;
    let first = &before["disagreements"][0];
    let position = first["position"].as_i64().unwrap();
    let system = first["unit"].as_str().unwrap().rsplit(" · ").next().unwrap().to_owned();
    assert_eq!(first["adjudicated"], serde_json::Value::Null);

    let path = format!("/studies/{study}/adjudicate/{position}");
    let page = bench.get(&path, Some(&rhea)).await;
    assert_eq!(page.status, StatusCode::OK, "{}", page.body);
    for shown in ["proposed", "baseline", "coreqa", "eva (primary)", "sam (second)", "wrong price"]
    {
        assert!(page.body.contains(shown), "{shown:?} not on the adjudication view");
    }
    let (eva, eva_csrf) = bench.login("eva").await;
    assert_eq!(bench.get(&path, Some(&eva)).await.status, StatusCode::FORBIDDEN);
    let asked = format!("study={study}&position={position}");
    assert_eq!(bench.post("/api/adjudication", Some(&eva), &asked).await.status, 403);
    let decide = |csrf: &str, label: &str| {
        format!("csrf={csrf}&study={study}&position={position}&system={system}&label={label}")
    };
    let refused = bench.post("/api/adjudicate", Some(&eva), &decide(&eva_csrf, "correct")).await;
    assert_eq!(refused.status, StatusCode::FORBIDDEN);
    let incomplete = bench.post("/api/adjudicate", Some(&rhea), &decide(&csrf, "incorrect")).await;
    assert_eq!(incomplete.status, StatusCode::BAD_REQUEST);
    assert!(incomplete.body.contains("needs its error category"), "{}", incomplete.body);
    let stored = bench.post("/api/adjudicate", Some(&rhea), &decide(&csrf, "correct")).await;
    assert_eq!(stored.status, StatusCode::OK, "{}", stored.body);

    // The raters' statistics are unchanged; the decision shows beside the disagreement.
    let after = results(None).await;
    assert_eq!(after["agreement"], before["agreement"]);
    assert_eq!(after["evaluator"], "eva");
    assert_eq!(after["disagreements"][0]["adjudicated"], "adjudicated: correct");
    assert_eq!(after["evaluators"], serde_json::json!(["adjudicated", "eva", "sam"]));
    // As an evaluator of its own: eva's labels with the one decision in place of hers.
    let adjudicated = results(Some("adjudicated")).await;
    assert!(adjudicated["coverage"].as_str().unwrap().starts_with("adjudicated labels"));
    let correct = |page: &serde_json::Value| -> u64 {
        let rates = page["rates"].as_array().unwrap();
        let row = rates.iter().find(|r| r["system"] == system.as_str() && r["subset"] == "overall");
        row.unwrap()["correct"].as_u64().unwrap()
    };
    let eva_label = first["labels"].as_str().unwrap().split(", ").next().unwrap().to_owned();
    let gained = u64::from(eva_label != "eva: correct");
    assert_eq!(correct(&adjudicated), correct(&after) + gained, "{eva_label}");

    // The export carries it, and `stats --labels --evaluator adjudicated` reads the page's
    // numbers from the file.
    let export = bench.get(&format!("/studies/{study}/export/labels.csv"), Some(&rhea)).await;
    let from_file =
        LabelSet::from_csv_str(&export.body, std::path::Path::new("labels.csv")).unwrap();
    let rows = from_file.labels().iter().filter(|l| l.evaluator == "adjudicated").count();
    assert_eq!(rows, 30, "one per output eva labelled");
    let cli = learn::stats::analyse(&from_file, Some("adjudicated")).unwrap();
    for row in &cli.rates {
        let shown = adjudicated["rates"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["system"] == row.system.as_str() && r["subset"] == row.subset.name())
            .unwrap();
        assert_eq!(shown["correct"].as_u64(), Some(row.correct));
    }
    assert_eq!(cli.agreement.len(), 1, "eva – sam only");

    // Cleared, the evaluator is gone again; and nobody can take its name.
    let cleared = bench.post("/api/adjudicate", Some(&rhea), &decide(&csrf, "clear")).await;
    assert_eq!(cleared.status, StatusCode::OK, "{}", cleared.body);
    assert_eq!(results(None).await["evaluators"], serde_json::json!(["eva", "sam"]));
    let taken = format!("csrf={csrf}&name=Adjudicated&password=12345678&role=evaluator");
    let account = bench.post("/api/create_account", Some(&rhea), &taken).await;
    assert_eq!(account.status, StatusCode::BAD_REQUEST);
    assert!(account.body.contains("reserved"), "{}", account.body);
}

/// Issue 21, 7: an archived study leaves its evaluators' lists and takes no labels until it
/// is brought back; deleting needs the study's name typed, and a study with labels only goes
/// once labels.csv was exported after its last label change.
#[tokio::test]
async fn archiving_pauses_a_study_and_deleting_needs_its_name_and_an_export() {
    let bench = Bench::new().await;
    let study = bench.study;
    let (eva, csrf) = bench.login("eva").await;
    let (rhea, rhea_csrf) = bench.login("rhea").await;
    let save =
        |client: &str, revision: i64| save_form(&csrf, study, 0, 1, client, revision, "correct");
    assert_eq!(bench.post("/api/save_label", Some(&eva), &save("a-1", 1)).await.status, 200);

    let archive = |on: bool| format!("csrf={rhea_csrf}&study={study}&archived={on}");
    assert_eq!(bench.post("/api/archive_study", Some(&rhea), &archive(true)).await.status, 200);
    let mine = bench.post("/api/assignments", Some(&eva), "").await;
    assert!(!mine.body.contains("fixture"), "{}", mine.body);
    let refused = bench.post("/api/save_label", Some(&eva), &save("a-2", 2)).await;
    assert_eq!(refused.status, StatusCode::BAD_REQUEST);
    assert!(refused.body.contains("archived"), "{}", refused.body);
    assert_eq!(bench.post("/api/archive_study", Some(&rhea), &archive(false)).await.status, 200);
    assert!(bench.post("/api/assignments", Some(&eva), "").await.body.contains("fixture"));
    assert_eq!(bench.post("/api/save_label", Some(&eva), &save("a-3", 3)).await.status, 200);

    let delete = |confirm: &str| format!("csrf={rhea_csrf}&study={study}&confirm={confirm}");
    let wrong = bench.post("/api/delete_study", Some(&rhea), &delete("fixtures")).await;
    assert_eq!(wrong.status, StatusCode::BAD_REQUEST);
    assert!(wrong.body.contains("type the study's name"), "{}", wrong.body);
    let unexported = bench.post("/api/delete_study", Some(&rhea), &delete("fixture")).await;
    assert_eq!(unexported.status, StatusCode::BAD_REQUEST);
    assert!(unexported.body.contains("download labels.csv first"), "{}", unexported.body);
    let export = bench.get(&format!("/studies/{study}/export/labels.csv"), Some(&rhea)).await;
    assert_eq!(export.status, StatusCode::OK);
    let evaluator = bench.post("/api/delete_study", Some(&eva), &delete("fixture")).await;
    assert_eq!(evaluator.status, StatusCode::FORBIDDEN);
    let deleted = bench.post("/api/delete_study", Some(&rhea), &delete("fixture")).await;
    assert!(deleted.status.is_success() || deleted.status.is_redirection(), "{}", deleted.body);
    let left: i64 = crate::on_db!(&bench.pool, |p| sqlx::query_scalar("SELECT (SELECT COUNT(*) FROM studies) + (SELECT COUNT(*) FROM items) + (SELECT COUNT(*) FROM labels) + (SELECT COUNT(*) FROM transcripts)")
        .fetch_one(p).await)
        .unwrap();
    assert_eq!(left, 0, "everything of the study is gone");
    assert_eq!(bench.get(&format!("/studies/{study}"), Some(&rhea)).await.status, 404);
}

/// Issue 21, 8: a researcher's home page leads with the studies and their progress — items
/// done per evaluator, κ so far, the last label — with the database status folded below.
#[tokio::test]
async fn the_researchers_home_leads_with_progress() {
    let (bench, rhea) = labelled().await;
    let home = bench.get("/", Some(&rhea)).await;
    assert_eq!(home.status, StatusCode::OK);
    let body = &home.body;
    let overlap = bench.overlap_positions().await;
    // (labelled() has sam label his whole overlap queue.)
    let sam_done = overlap.len();
    for part in [
        "eva (primary) 10 / 40".to_owned(),
        format!("sam (second) {sam_done} / {}", overlap.len()),
        "κ = ".to_owned(),
        "Database status".to_owned(),
    ] {
        assert!(body.contains(&part), "{part:?} not on the home page");
    }
    let studies = body.find(r#"id="studies""#).unwrap();
    let status = body.find(r#"id="database-status""#).unwrap();
    assert!(studies < status, "the studies come first");
}

/// The ASR-noise table counts the items whose answered customer turn (the last of the context)
/// was recognised with noise — read per item from the stored transcript, where two items of
/// one interaction share turns: item 0 ends on a noisy turn, item 2 (the same interaction,
/// later) on a clean one after it.
#[tokio::test]
async fn the_asr_table_reads_each_items_own_last_turn() {
    let mut set = crate::labeling::evaluation_set();
    let noisy =
        learn::evalset::ContextTurn { asr_noise: Some(true), ..set.items[0].context[0].clone() };
    let clean = learn::evalset::ContextTurn { asr_noise: Some(false), ..noisy.clone() };
    let shopkeeper = learn::evalset::ContextTurn {
        actor: learn::sim::action::Actor::Shopkeeper,
        asr_noise: None,
        utterance: "this one is 500 dollars".into(),
        ..clean.clone()
    };
    set.items[0].context = vec![noisy.clone()];
    set.items[2].interaction_id = set.items[0].interaction_id.clone();
    set.items[2].database_id = set.items[0].database_id.clone();
    set.items[2].turn = 4;
    set.items[2].context = vec![noisy, shopkeeper, clean];
    let bench = Bench::with(&set, "ours").await;
    let transcripts: i64 = crate::on_db!(&bench.pool, |p| sqlx::query_scalar(
        "SELECT COUNT(*) FROM items WHERE transcript_id IS NOT NULL"
    )
    .fetch_one(p)
    .await)
    .unwrap();
    assert!(transcripts >= 2, "the items are stored through shared transcripts");
    label_correct(&bench, "eva", &[0, 2]).await;
    let (rhea, _) = bench.login("rhea").await;
    let page = bench.post("/api/results", Some(&rhea), &format!("study={}", bench.study)).await;
    let page: serde_json::Value = serde_json::from_str(&page.body).unwrap();
    let asr = page["asr"].as_array().unwrap();
    assert_eq!(asr.len(), 3, "{asr:?}");
    for row in asr {
        assert_eq!((row["correct"].as_u64(), row["judged"].as_u64()), (Some(1), Some(1)), "{row}");
    }
}

/// Issue 21, 9: the results page asks for a fingerprint of the study's labels and computes the
/// numbers again only when it moved: it is the one the results were computed from, stays put
/// while nothing changes, and moves with a new label and with a relabel (same count).
#[tokio::test]
async fn the_results_fingerprint_moves_with_every_label_change() {
    let bench = Bench::new().await;
    let (rhea, _) = bench.login("rhea").await;
    let study = bench.study;
    let version = || async {
        let answer =
            bench.post("/api/results_version", Some(&rhea), &format!("study={study}")).await;
        assert_eq!(answer.status, StatusCode::OK, "{}", answer.body);
        answer.body
    };
    let empty = version().await;
    assert_eq!(empty, version().await);
    label_correct(&bench, "eva", &[0]).await;
    let one = version().await;
    assert_ne!(one, empty);
    let page = bench.post("/api/results", Some(&rhea), &format!("study={study}")).await;
    let page: serde_json::Value = serde_json::from_str(&page.body).unwrap();
    assert_eq!(
        serde_json::Value::String(page["version"].as_str().unwrap().to_owned()).to_string(),
        one
    );
    let (eva, csrf) = bench.login("eva").await;
    tokio::time::sleep(std::time::Duration::from_millis(5)).await;
    let form = save_form(&csrf, study, 0, 1, "relabel", 2, "cannot_judge");
    let saved = bench.post("/api/save_label", Some(&eva), &form).await;
    assert_eq!(saved.status, StatusCode::OK, "{}", saved.body);
    assert_ne!(version().await, one, "a relabel keeps the count but moves the fingerprint");
    let (sam, _) = bench.login("sam").await;
    let refused = bench.post("/api/results_version", Some(&sam), &format!("study={study}")).await;
    assert_eq!(refused.status, StatusCode::FORBIDDEN);
}
