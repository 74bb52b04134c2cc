-- Study management (issue 21, 7): an archived study is off its evaluators' lists
-- and takes no more labels (unarchiving undoes both); the time of the last
-- labels.csv export, so a study with labels is deleted only once they are saved.
ALTER TABLE studies ADD COLUMN archived_at TEXT;
ALTER TABLE studies ADD COLUMN labels_exported_at TEXT;
