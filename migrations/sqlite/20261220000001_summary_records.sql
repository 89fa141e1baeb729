-- Each summary row's figures also as one fixed-width binary record (`SummaryRow::packed`: six
-- little-endian f64, an absent one NaN, and the fragments as an i64), which `/v1/statistics`
-- joins and reads: copying records is several times faster than SQLite's float-to-text of every
-- figure at each request and the server's parse of it. SQLite has no SQL to write the bytes of a
-- float, so the rows stored before this migration get theirs from the server at start-up
-- (`db::results::pack_missing`); until then the statistics count them unreadable.
ALTER TABLE result_summaries ADD COLUMN packed BLOB;
