-- Secrets every workbench process behind one database shares (SQLite migration 13).
CREATE TABLE server_keys (
    name TEXT PRIMARY KEY,
    value BYTEA NOT NULL CHECK (length(value) >= 32)
);
