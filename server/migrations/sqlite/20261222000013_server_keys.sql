-- Secrets every workbench process behind one database shares (issue 23): the key that signs
-- messages carried in redirects (app::notice) was random per process, so a message signed by
-- one process was dropped by the next. Written once by the first process that starts.
CREATE TABLE server_keys (
    name TEXT PRIMARY KEY,
    value BLOB NOT NULL CHECK (length(value) >= 32)
);
