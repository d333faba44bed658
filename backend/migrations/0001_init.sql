-- The store's first schema: runs and what they produce (metrics, periodic
-- evaluations, checkpoints, replays), batches of runs (the harness's grid), protocol
-- evaluations, and the job queue with its workers. Written in the SQL that SQLite
-- and PostgreSQL share; @ID@ and @BLOB@ are replaced per engine (store/dialect.rs).
-- Times are BIGINT milliseconds since the Unix epoch; flags are BIGINT 0/1.

CREATE TABLE batches (
    id @ID@,
    origin TEXT NOT NULL,
    grid TEXT NOT NULL,
    status TEXT NOT NULL,
    cells BIGINT NOT NULL,
    cells_done BIGINT NOT NULL DEFAULT 0,
    cells_failed BIGINT NOT NULL DEFAULT 0,
    report_stamp BIGINT NOT NULL DEFAULT -1,
    created_at BIGINT NOT NULL,
    updated_at BIGINT NOT NULL,
    finished_at BIGINT
);

CREATE TABLE runs (
    id @ID@,
    origin TEXT NOT NULL,
    batch_id BIGINT REFERENCES batches(id) ON DELETE CASCADE,
    method TEXT NOT NULL,
    scenario TEXT NOT NULL,
    n BIGINT NOT NULL,
    seed BIGINT NOT NULL,
    profile TEXT NOT NULL,
    overrides TEXT NOT NULL,
    spec TEXT NOT NULL,
    config_toml TEXT NOT NULL,
    final_eval TEXT,
    episodes BIGINT NOT NULL,
    episodes_done BIGINT NOT NULL DEFAULT 0,
    env_steps BIGINT NOT NULL DEFAULT 0,
    train_seconds DOUBLE PRECISION NOT NULL DEFAULT 0,
    status TEXT NOT NULL,
    stop_reason TEXT,
    error TEXT,
    budget TEXT,
    replay_every BIGINT NOT NULL,
    device TEXT NOT NULL,
    return_recent DOUBLE PRECISION,
    win_rate DOUBLE PRECISION,
    win_rate_episode BIGINT,
    checkpoint_episode BIGINT,
    folder TEXT,
    import_key TEXT UNIQUE,
    created_at BIGINT NOT NULL,
    updated_at BIGINT NOT NULL,
    started_at BIGINT,
    finished_at BIGINT
);
CREATE INDEX runs_status ON runs (status);
CREATE INDEX runs_batch ON runs (batch_id);
CREATE INDEX runs_created ON runs (created_at);

CREATE TABLE metrics (
    run_id BIGINT NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
    episode BIGINT NOT NULL,
    ret DOUBLE PRECISION NOT NULL,
    outcome TEXT NOT NULL,
    epsilon DOUBLE PRECISION NOT NULL,
    loss DOUBLE PRECISION,
    decisions BIGINT NOT NULL,
    seconds DOUBLE PRECISION NOT NULL,
    PRIMARY KEY (run_id, episode)
);

CREATE TABLE evals (
    run_id BIGINT NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
    episode BIGINT NOT NULL,
    win_rate DOUBLE PRECISION NOT NULL,
    win_rate_std DOUBLE PRECISION,
    return_mean DOUBLE PRECISION NOT NULL,
    return_std DOUBLE PRECISION,
    draw_rate DOUBLE PRECISION NOT NULL,
    loss_rate DOUBLE PRECISION NOT NULL,
    PRIMARY KEY (run_id, episode)
);

CREATE TABLE checkpoints (
    id @ID@,
    run_id BIGINT NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
    episode BIGINT NOT NULL,
    kind TEXT NOT NULL,
    storage TEXT NOT NULL,
    path TEXT NOT NULL,
    bytes BIGINT NOT NULL,
    lease_token BIGINT NOT NULL,
    created_at BIGINT NOT NULL,
    UNIQUE (run_id, kind, episode)
);

CREATE TABLE jobs (
    id @ID@,
    kind TEXT NOT NULL,
    class TEXT NOT NULL,
    run_id BIGINT UNIQUE REFERENCES runs(id) ON DELETE CASCADE,
    batch_id BIGINT REFERENCES batches(id) ON DELETE CASCADE,
    evaluation_id BIGINT,
    payload TEXT NOT NULL,
    state TEXT NOT NULL,
    priority BIGINT NOT NULL DEFAULT 0,
    auto_retry BIGINT NOT NULL DEFAULT 1,
    attempts BIGINT NOT NULL DEFAULT 0,
    max_attempts BIGINT NOT NULL DEFAULT 5,
    lease_owner TEXT,
    lease_token BIGINT NOT NULL DEFAULT 0,
    lease_until BIGINT,
    heartbeat_at BIGINT,
    stop_requested TEXT,
    error TEXT,
    created_at BIGINT NOT NULL,
    updated_at BIGINT NOT NULL,
    finished_at BIGINT
);
CREATE INDEX jobs_claim ON jobs (state, class, priority DESC, id);

CREATE TABLE workers (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    host TEXT NOT NULL,
    pid BIGINT NOT NULL,
    slots BIGINT NOT NULL,
    started_at BIGINT NOT NULL,
    heartbeat_at BIGINT NOT NULL,
    version TEXT NOT NULL
);

CREATE TABLE batch_yardsticks (
    batch_id BIGINT NOT NULL REFERENCES batches(id) ON DELETE CASCADE,
    scenario TEXT NOT NULL,
    result TEXT NOT NULL,
    job_id BIGINT UNIQUE,
    PRIMARY KEY (batch_id, scenario)
);

CREATE TABLE evaluations (
    id @ID@,
    run_id BIGINT REFERENCES runs(id) ON DELETE CASCADE,
    batch_id BIGINT REFERENCES batches(id) ON DELETE CASCADE,
    purpose TEXT NOT NULL,
    policy TEXT NOT NULL,
    scenario TEXT NOT NULL,
    checkpoint_episode BIGINT,
    seeds TEXT NOT NULL,
    layout TEXT NOT NULL,
    record TEXT NOT NULL,
    status TEXT NOT NULL,
    job_id BIGINT UNIQUE,
    win_rate_mean DOUBLE PRECISION,
    win_rate_std DOUBLE PRECISION,
    return_mean DOUBLE PRECISION,
    return_std DOUBLE PRECISION,
    draw_rate DOUBLE PRECISION,
    loss_rate DOUBLE PRECISION,
    episodes BIGINT,
    report TEXT,
    error TEXT,
    created_at BIGINT NOT NULL,
    finished_at BIGINT
);
CREATE INDEX evaluations_run ON evaluations (run_id);

CREATE TABLE replays (
    id @ID@,
    kind TEXT NOT NULL,
    run_id BIGINT REFERENCES runs(id) ON DELETE CASCADE,
    evaluation_id BIGINT REFERENCES evaluations(id) ON DELETE CASCADE,
    episode BIGINT NOT NULL,
    seed BIGINT NOT NULL,
    scenario TEXT NOT NULL,
    n BIGINT NOT NULL,
    steps BIGINT NOT NULL,
    outcome TEXT NOT NULL,
    raw_bytes BIGINT NOT NULL,
    stored_bytes BIGINT NOT NULL,
    digest TEXT NOT NULL,
    created_at BIGINT NOT NULL
);
CREATE INDEX replays_run ON replays (run_id);


CREATE TABLE replay_blobs (
    replay_id BIGINT PRIMARY KEY REFERENCES replays(id) ON DELETE CASCADE,
    data @BLOB@ NOT NULL
);
