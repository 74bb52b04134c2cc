-- Accounts can be deactivated (issue 21, 5): NULL = active. A deactivated
-- account cannot sign in and its sessions are deleted; its labels stay.
ALTER TABLE users ADD COLUMN deactivated_at TEXT;
