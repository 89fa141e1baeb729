-- Which worker holds (or last held) a job: `host:pid/index` of the process that claimed it,
-- or the name a `collide worker --name` gave. Claims from several processes are told apart
-- by it; a job's writes are fenced by `attempts`, not by this name.
ALTER TABLE jobs ADD COLUMN worker TEXT;
