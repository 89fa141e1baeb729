-- Batches belong to the caller that sent them (`owner`: the caller's name from the tokens file;
-- '' on a server without tokens, and for every batch stored before this migration), and an
-- Idempotency-Key is one caller's: the same key from two callers names two batches.
--
-- SQLite cannot drop the column-wide UNIQUE of `idempotency_key`, and rebuilding `batches`
-- needs foreign keys off, which sqlx's SQLite migrations (always in a transaction) cannot do:
-- a DROP TABLE with them on would cascade to every job. So the keys move to a new column with
-- the per-caller constraint, and the old column is left empty (NULLs never collide).
ALTER TABLE batches ADD COLUMN owner TEXT NOT NULL DEFAULT '';
ALTER TABLE batches ADD COLUMN caller_idempotency_key TEXT;
UPDATE batches SET caller_idempotency_key = idempotency_key, idempotency_key = NULL;
CREATE UNIQUE INDEX batches_by_idempotency_key ON batches (owner, caller_idempotency_key);
-- A caller's own batches, for the listings and statistics scoped to them.
CREATE INDEX batches_by_owner ON batches (owner, seq);
