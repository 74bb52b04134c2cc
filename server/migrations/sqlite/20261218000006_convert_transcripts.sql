-- Converts the items of studies imported before migration 5 to shared transcripts: for each
-- (study, interaction) the longest stored history becomes the transcript, and an item points
-- at it only if its own history is exactly the transcript's first turns (checked here, in
-- SQL); only then is its copy dropped. An item that fails the check keeps its own copy, so
-- the conversion never changes what an item shows.
INSERT INTO transcripts (study_id, interaction_id, turns_json)
SELECT study_id, interaction_id, context_json FROM (
    SELECT study_id, interaction_id, context_json,
           ROW_NUMBER() OVER (PARTITION BY study_id, interaction_id
                              ORDER BY json_array_length(context_json) DESC, id) AS rank
    FROM items WHERE transcript_id IS NULL AND context_json <> ''
) WHERE rank = 1
ON CONFLICT (study_id, interaction_id) DO NOTHING;

UPDATE items SET
    transcript_id = (SELECT t.id FROM transcripts t
                     WHERE t.study_id = items.study_id AND t.interaction_id = items.interaction_id),
    context_turns = json_array_length(context_json)
WHERE transcript_id IS NULL AND context_json <> ''
  AND json(context_json) = (
      SELECT json_group_array(json(turn)) FROM (
          SELECT j.value AS turn FROM transcripts t, json_each(t.turns_json) j
          WHERE t.study_id = items.study_id AND t.interaction_id = items.interaction_id
            AND j.key < json_array_length(items.context_json)
          ORDER BY j.key));

UPDATE items SET context_json = '' WHERE transcript_id IS NOT NULL;

DELETE FROM transcripts WHERE id NOT IN (SELECT transcript_id FROM items WHERE transcript_id IS NOT NULL);
