-- Guidelines (issue 20, 10 / issue 21, 7): a study's instructions to its
-- evaluators, in Markdown, set on the study page or at import. NULL means the
-- paper's guidelines (learn::evalset::PAPER_GUIDELINES).
ALTER TABLE studies ADD COLUMN instructions TEXT;
