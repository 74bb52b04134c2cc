-- Each account's keyboard shortcuts of the item screen (issue 20, 14): JSON
-- {"enabled": bool, "keys": [...]} as app::pages::item::keymap::KeyMap writes
-- it; NULL means the defaults.
ALTER TABLE users ADD COLUMN shortcuts TEXT;
