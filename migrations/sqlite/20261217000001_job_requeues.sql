-- Graceful requeues (a shutdown put the running job back): claims that did not crash. A job
-- fails after `max_attempts` crashes, that is claims minus requeues, so restarting a server
-- never uses up a healthy job's allowance.
ALTER TABLE jobs ADD COLUMN requeues INTEGER NOT NULL DEFAULT 0;
