-- Time on item on PostgreSQL moves from the AFTER triggers into the label submit itself (a
-- data-modifying CTE beside the upsert in app::pages::item::store::save, still one statement):
-- the triggers' per-row AFTER queue and PL/pgSQL calls were the largest single cost of a submit
-- (two processes under 50 saturating evaluators: p99 99 ms with them; see README benchmarks).
-- The save is the only statement that writes a label's duration; migrate-store copies the
-- visits after the labels, exactly. SQLite keeps its triggers (migration 3).
DROP TRIGGER labels_time_on_item_insert ON labels;
DROP TRIGGER labels_time_on_item_update ON labels;
DROP FUNCTION labels_time_on_item();
