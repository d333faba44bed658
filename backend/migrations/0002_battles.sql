-- Battles: episodes of a non-learning blue (the expert, a yardstick) or a run's
-- policy against the red expert, played at sim rate for the live view, each saved as
-- a replay.

CREATE TABLE battles (
    id @ID@,
    scenario TEXT NOT NULL,
    blue TEXT NOT NULL,
    run_id BIGINT REFERENCES runs(id) ON DELETE CASCADE,
    seed BIGINT NOT NULL,
    episodes BIGINT NOT NULL,
    episodes_done BIGINT NOT NULL DEFAULT 0,
    pace BIGINT NOT NULL,
    status TEXT NOT NULL,
    error TEXT,
    created_at BIGINT NOT NULL,
    updated_at BIGINT NOT NULL,
    finished_at BIGINT
);

ALTER TABLE replays ADD COLUMN battle_id BIGINT REFERENCES battles(id) ON DELETE CASCADE;
ALTER TABLE jobs ADD COLUMN battle_id BIGINT REFERENCES battles(id) ON DELETE CASCADE;
