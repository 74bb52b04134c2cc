-- Time on item follows every label write inside the database: the label
-- submit is then one statement on the writer connection (the hot path of
-- labeling), and no label can carry more time than its item's visit.

CREATE TRIGGER labels_time_on_item_insert AFTER INSERT ON labels
BEGIN
    INSERT INTO item_visits (item_id, evaluator_id, duration_ms)
    SELECT o.item_id, NEW.evaluator_id, NEW.duration_ms FROM outputs o WHERE o.id = NEW.output_id
    ON CONFLICT (item_id, evaluator_id) DO UPDATE SET
        duration_ms = MAX(item_visits.duration_ms, excluded.duration_ms),
        updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now');
END;

CREATE TRIGGER labels_time_on_item_update AFTER UPDATE OF duration_ms ON labels
BEGIN
    INSERT INTO item_visits (item_id, evaluator_id, duration_ms)
    SELECT o.item_id, NEW.evaluator_id, NEW.duration_ms FROM outputs o WHERE o.id = NEW.output_id
    ON CONFLICT (item_id, evaluator_id) DO UPDATE SET
        duration_ms = MAX(item_visits.duration_ms, excluded.duration_ms),
        updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now');
END;
