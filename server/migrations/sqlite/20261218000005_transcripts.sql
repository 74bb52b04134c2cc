-- Each interaction's turns stored once (issue 19): an item stored the whole interaction so far,
-- so a long interaction's early turns were copied into every later item. Items imported from
-- now on point at their interaction's transcript and say how many of its turns they show;
-- items imported before keep their own `context_json` (both forms are read).
CREATE TABLE transcripts (
    id INTEGER PRIMARY KEY,
    study_id INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    interaction_id TEXT NOT NULL,
    turns_json TEXT NOT NULL,
    UNIQUE (study_id, interaction_id)
);

ALTER TABLE items ADD COLUMN transcript_id INTEGER REFERENCES transcripts (id);
ALTER TABLE items ADD COLUMN context_turns INTEGER CHECK (context_turns >= 0);
