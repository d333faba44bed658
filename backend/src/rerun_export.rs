//! Rerun output of battles (built with `--features rerun` only): one function logs a
//! recorded episode to a Rerun stream, used by `swarm replay export --rrd` (a `.rrd`
//! file) and by `swarm train --rerun` (each training battle streamed to a running
//! viewer). Entities, on the `step` timeline (docs/design/rerun.md):
//!
//! - `arena/bounds`, `arena/walls`: line strips (static);
//! - `arena/{blue,red}/robots`: points coloured by team, radius the robot's, labelled
//!   with index, vitality and macro-action; dead robots stay where they fell, grey and
//!   half size, labelled `dead`;
//! - `arena/{blue,red}/headings`: arrows of the living robots' headings;
//! - `arena/{blue,red}/subgoals`: a line from each living robot to its subgoal;
//! - `arena/launches` (arrows shooter -> target), `arena/hits` (points on the target),
//!   shown on the step they happen;
//! - `events/launch`, `events/hit`, `events/outcome`: text log entries;
//! - `scalars/return` (the blue team's return so far, the env's reward summed),
//!   `scalars/vitality/blue`, `scalars/vitality/red`: scalar series;
//! - `info`: a markdown note of scenario, seed, steps and outcome (static).

use crate::error::CliError;
use re_sdk::{RecordingStream, RecordingStreamBuilder, RecordingStreamError};
use re_sdk_types::archetypes::{
    Arrows2D, LineStrips2D, Points2D, Scalars, SeriesLines, TextDocument, TextLog,
};
use re_sdk_types::components::{Color, TextLogLevel};
use std::path::Path;
use std::time::Duration;
use swarm_sim::record::{Frame, Recording};
use swarm_sim::Outcome;

/// The application id of every stream this crate writes.
pub const APP_ID: &str = "swarm-arena";

/// The timeline of frames: a frame's `step` (0 for the initial state).
pub const TIMELINE: &str = "step";

const BLUE: [u8; 4] = [66, 133, 244, 255];
const RED: [u8; 4] = [219, 68, 55, 255];
const DEAD: [u8; 4] = [140, 140, 140, 160];
const WALL: [u8; 4] = [200, 200, 200, 255];
const BOUNDS: [u8; 4] = [110, 110, 110, 255];
const HIT: [u8; 4] = [255, 170, 0, 255];

/// The two teams: name, colour, and the range of robot indices (blue `0..n`, red
/// `n..2n`).
fn teams(n: usize) -> [(&'static str, [u8; 4], std::ops::Range<usize>); 2] {
    [("blue", BLUE, 0..n), ("red", RED, n..2 * n)]
}

fn team_of(i: usize, n: usize) -> (&'static str, usize) {
    if i < n {
        ("blue", i)
    } else {
        ("red", i - n)
    }
}

/// Checks what the logger indexes: every frame has `2n` robots and every launch and
/// hit names two of them. A recording that passes logs without a panic.
pub fn check(rec: &Recording) -> Result<(), String> {
    let m = 2 * rec.n;
    if rec.frames.is_empty() {
        return Err("the recording has no frames".into());
    }
    for (k, f) in rec.frames.iter().enumerate() {
        if f.robots.len() != m {
            return Err(format!(
                "frame {k} has {} robots, the scenario {} robots (n = {})",
                f.robots.len(),
                m,
                rec.n
            ));
        }
        if let Some(p) = f
            .launches
            .iter()
            .chain(&f.hits)
            .find(|p| p.iter().any(|&i| i as usize >= m))
        {
            return Err(format!(
                "frame {k}: a launch or hit names robot {:?} of {m}",
                p
            ));
        }
    }
    Ok(())
}

/// The blue team's reward at each frame (0 at frame 0), as the env computes it from
/// the state: the change of the vitality difference (blue minus red) times
/// `reward.scale`, `reward.kill_bonus` per red robot destroyed, minus
/// `reward.death_penalty` per blue robot destroyed, and `reward.win_bonus`
/// on the last frame of a won episode. Summed in f32 in frame order, it is the
/// episode's return that `swarm sim` and `swarm train` report.
pub fn rewards(rec: &Recording) -> Vec<f32> {
    let r = &rec.config.reward;
    let n = rec.n;
    let vit = |f: &Frame, range: std::ops::Range<usize>| -> i64 {
        f.robots[range].iter().map(|x| i64::from(x.vitality)).sum()
    };
    let mut prev_diff = 0i64;
    let last = rec.frames.len().saturating_sub(1);
    let mut out = vec![0.0f32];
    for (k, pair) in rec.frames.windows(2).enumerate() {
        let (before, f) = (&pair[0], &pair[1]);
        let diff = vit(f, 0..n) - vit(f, n..2 * n);
        let killed = |range: std::ops::Range<usize>| {
            range
                .filter(|&i| before.robots[i].alive && !f.robots[i].alive)
                .count() as f32
        };
        let mut reward = r.scale * (diff - prev_diff) as f32 + r.kill_bonus * killed(n..2 * n)
            - r.death_penalty * killed(0..n);
        prev_diff = diff;
        if k + 1 == last && rec.outcome == Some(Outcome::Win) {
            reward += r.win_bonus;
        }
        out.push(reward);
    }
    out.truncate(rec.frames.len());
    out
}

/// The static part: the arena's bounds and walls, the series' names and colours, and
/// a note on the episode.
fn log_static(stream: &RecordingStream, rec: &Recording) -> Result<(), RecordingStreamError> {
    let map = &rec.map;
    let (w, h) = (map.width / 2.0, map.height / 2.0);
    stream.log_static(
        "arena/bounds",
        &LineStrips2D::new([[[-w, -h], [w, -h], [w, h], [-w, h], [-w, -h]]])
            .with_colors([BOUNDS])
            .with_radii([map.wall_thickness / 2.0]),
    )?;
    stream.log_static(
        "arena/walls",
        &LineStrips2D::new(map.walls.iter().map(|w| [[w[0], w[1]], [w[2], w[3]]]))
            .with_colors([WALL])
            .with_radii([map.wall_thickness / 2.0]),
    )?;
    stream.log_static(
        "scalars/return",
        &SeriesLines::new()
            .with_names(["return"])
            .with_colors([BLUE]),
    )?;
    for (team, colour, _) in teams(rec.n) {
        stream.log_static(
            format!("scalars/vitality/{team}"),
            &SeriesLines::new()
                .with_names([format!("{team} vitality")])
                .with_colors([colour]),
        )?;
    }
    let outcome = rec.outcome.map_or("unfinished", |o| o.name());
    stream.log_static(
        "info",
        &TextDocument::from_markdown(format!(
            "# {} episode\n\n- scenario: {} ({} robots per team)\n- map: {}\n- seed: {}\n\
             - steps: {}\n- outcome for blue: {outcome}\n",
            rec.scenario,
            rec.scenario,
            rec.n,
            map.name,
            rec.seed,
            rec.frames.len().saturating_sub(1),
        )),
    )?;
    Ok(())
}

/// One team's robots, headings and subgoals at a frame.
fn log_team(
    stream: &RecordingStream,
    rec: &Recording,
    f: &Frame,
    (team, colour, range): (&str, [u8; 4], std::ops::Range<usize>),
) -> Result<(), RecordingStreamError> {
    let radius = rec.config.robot.radius;
    let full = rec.config.robot.vitality;
    let robots = &f.robots[range];
    let letter = if team == "blue" { 'B' } else { 'R' };
    stream.log(
        format!("arena/{team}/robots"),
        &Points2D::new(robots.iter().map(|r| [r.x, r.y]))
            .with_colors(
                robots
                    .iter()
                    .map(|r| Color::from(if r.alive { colour } else { DEAD })),
            )
            .with_radii(
                robots
                    .iter()
                    .map(|r| if r.alive { radius } else { radius / 2.0 }),
            )
            .with_labels(robots.iter().enumerate().map(|(i, r)| {
                if r.alive {
                    format!(
                        "{letter}{i} {}/{full} {}",
                        r.vitality,
                        r.macro_action.name()
                    )
                } else {
                    format!("{letter}{i} dead")
                }
            })),
    )?;
    let alive: Vec<_> = robots.iter().filter(|r| r.alive).collect();
    let length = 2.5 * radius;
    stream.log(
        format!("arena/{team}/headings"),
        &Arrows2D::from_vectors(
            alive
                .iter()
                .map(|r| [length * r.heading.cos(), length * r.heading.sin()]),
        )
        .with_origins(alive.iter().map(|r| [r.x, r.y]))
        .with_colors([colour]),
    )?;
    let faded = [colour[0], colour[1], colour[2], 110];
    stream.log(
        format!("arena/{team}/subgoals"),
        &LineStrips2D::new(alive.iter().map(|r| [[r.x, r.y], r.subgoal]))
            .with_colors([faded])
            .with_radii([radius / 6.0]),
    )?;
    Ok(())
}

/// Logs a recorded episode to `stream`, frame by frame on the [`TIMELINE`] timeline
/// (the entities of this module's documentation). The recording must pass [`check`].
pub fn log_episode(stream: &RecordingStream, rec: &Recording) -> Result<(), RecordingStreamError> {
    log_static(stream, rec)?;
    let n = rec.n;
    let radius = rec.config.robot.radius;
    let rewards = rewards(rec);
    let mut ret = 0.0f32;
    let mut shown_events = false;
    for (k, f) in rec.frames.iter().enumerate() {
        stream.set_time_sequence(TIMELINE, i64::from(f.step));
        for t in teams(n) {
            log_team(stream, rec, f, t)?;
        }
        // Launches and hits show on their step only: an empty batch clears them.
        let events = !f.launches.is_empty() || !f.hits.is_empty();
        if events || shown_events {
            let pos = |i: u32| {
                let r = &f.robots[i as usize];
                [r.x, r.y]
            };
            stream.log(
                "arena/launches",
                &Arrows2D::from_vectors(f.launches.iter().map(|&[s, t]| {
                    let (a, b) = (pos(s), pos(t));
                    [b[0] - a[0], b[1] - a[1]]
                }))
                .with_origins(f.launches.iter().map(|&[s, _]| pos(s)))
                .with_colors(
                    f.launches
                        .iter()
                        .map(|&[s, _]| Color::from(if (s as usize) < n { BLUE } else { RED })),
                ),
            )?;
            stream.log(
                "arena/hits",
                &Points2D::new(f.hits.iter().map(|&[_, t]| pos(t)))
                    .with_colors([HIT])
                    .with_radii([1.4 * radius]),
            )?;
        }
        shown_events = events;
        for &[s, t] in &f.launches {
            let ((st, si), (tt, ti)) = (team_of(s as usize, n), team_of(t as usize, n));
            stream.log(
                "events/launch",
                &TextLog::new(format!("{st} {si} launches at {tt} {ti}"))
                    .with_level(TextLogLevel::INFO),
            )?;
        }
        for &[s, t] in &f.hits {
            let ((st, si), (tt, ti)) = (team_of(s as usize, n), team_of(t as usize, n));
            let target = &f.robots[t as usize];
            let left = if target.alive {
                format!("vitality {} left", target.vitality)
            } else {
                "destroyed".to_string()
            };
            stream.log(
                "events/hit",
                &TextLog::new(format!("{tt} {ti} hit by {st} {si}: {left}"))
                    .with_level(TextLogLevel::WARN),
            )?;
        }
        ret += rewards[k];
        stream.log("scalars/return", &Scalars::new([f64::from(ret)]))?;
        for (team, _, range) in teams(n) {
            let v: u32 = f.robots[range].iter().map(|r| r.vitality).sum();
            stream.log(
                format!("scalars/vitality/{team}"),
                &Scalars::new([f64::from(v)]),
            )?;
        }
        if k + 1 == rec.frames.len() {
            if let Some(o) = rec.outcome {
                stream.log(
                    "events/outcome",
                    &TextLog::new(format!("{} for blue, return {ret:.3}", o.name()))
                        .with_level(TextLogLevel::INFO),
                )?;
            }
        }
    }
    Ok(())
}

/// A stream builder for `rec`: this crate's application id, a recording id from the
/// recording's digest (the same episode exported twice is the same recording), and
/// no wall-clock timeline (the `step` timeline is the episode's time).
fn builder(rec: &Recording, name: String) -> RecordingStreamBuilder {
    RecordingStreamBuilder::new(APP_ID)
        .recording_id(format!("{:016x}", rec.digest()))
        .recording_name(name)
        .enabled(true)
}

fn rerun_error(what: &str) -> impl Fn(RecordingStreamError) -> CliError + '_ {
    move |e| CliError::Runtime(format!("{what}: {e}"))
}

/// Writes `rec` to the `.rrd` file `out` (through `OUT.partial` and a rename, so a
/// failed export leaves no half-written file). Returns the file's size in bytes.
pub fn save(rec: &Recording, out: &Path, name: String) -> Result<u64, CliError> {
    check(rec).map_err(|e| CliError::Input(format!("not a valid recording: {e}")))?;
    let shown = out.display().to_string();
    let mut partial = out.as_os_str().to_owned();
    partial.push(".partial");
    let partial = std::path::PathBuf::from(partial);
    // Creating it first names the problem with the path given (the sink's error names
    // the temporary file).
    std::fs::File::create(&partial).map_err(|e| CliError::Input(format!("--rrd {shown}: {e}")))?;
    let stream = builder(rec, name)
        .save(&partial)
        .map_err(|e| CliError::Input(format!("--rrd {shown}: {e}")))?;
    stream.set_log_time_enabled(false);
    let logged = log_episode(&stream, rec).map_err(rerun_error(&shown));
    let flushed = stream
        .flush_blocking()
        .map_err(|e| CliError::Runtime(format!("--rrd {shown}: {e}")));
    // Dropping the last handle closes the file sink, which writes the footer.
    drop(stream);
    if let Err(e) = logged.and(flushed) {
        std::fs::remove_file(&partial).ok();
        return Err(e);
    }
    std::fs::rename(&partial, out).map_err(|e| {
        std::fs::remove_file(&partial).ok();
        CliError::Input(format!("--rrd {shown}: {e}"))
    })?;
    std::fs::metadata(out)
        .map(|m| m.len())
        .map_err(|e| CliError::Runtime(format!("--rrd {shown}: {e}")))
}

/// How long [`Live::new`] waits for the viewer's port to answer.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);

/// A live stream of battles to a running Rerun viewer (`swarm train --rerun`): each
/// episode becomes its own recording in the viewer, named after the run and episode.
pub struct Live {
    url: String,
}

impl Live {
    /// Checks that `url` is a viewer's gRPC proxy address
    /// (`rerun+http://HOST:PORT/proxy`) and that something listens there, so a run does
    /// not train for minutes into the void; both failures are bad input.
    pub fn new(url: &str) -> Result<Live, CliError> {
        use re_sdk::external::re_uri::RedapUri;
        use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
        let hint = "start a viewer with `rerun` (pip install rerun-sdk==0.36.3), or give its \
                    address: --rerun rerun+http://HOST:PORT/proxy";
        let origin = match url.parse::<RedapUri>() {
            Ok(RedapUri::Proxy(p)) => p.origin,
            Ok(_) => {
                return Err(CliError::Input(format!(
                    "--rerun {url}: not a viewer's address (the path must be /proxy); {hint}"
                )))
            }
            Err(e) => return Err(CliError::Input(format!("--rerun {url}: {e}; {hint}"))),
        };
        let host = origin.format_host();
        let host = host.trim_start_matches('[').trim_end_matches(']');
        let addrs: Vec<SocketAddr> = (host, origin.port)
            .to_socket_addrs()
            .map_err(|e| CliError::Input(format!("--rerun {url}: {e}; {hint}")))?
            .collect();
        let reached = addrs
            .iter()
            .any(|a| TcpStream::connect_timeout(a, CONNECT_TIMEOUT).is_ok());
        if !reached {
            return Err(CliError::Input(format!(
                "--rerun {url}: no Rerun viewer answers there; {hint}"
            )));
        }
        Ok(Live {
            url: url.to_string(),
        })
    }

    /// Streams one episode as the recording `name`. A viewer that went away meanwhile
    /// loses the episode (the SDK waits a few seconds for it), training goes on.
    pub fn episode(&self, rec: &Recording, name: String) -> Result<(), CliError> {
        check(rec).map_err(|e| CliError::Runtime(format!("a training recording: {e}")))?;
        let stream = builder(rec, name)
            .connect_grpc_opts(self.url.clone())
            .map_err(rerun_error(&self.url))?;
        stream.set_log_time_enabled(false);
        log_episode(&stream, rec).map_err(rerun_error(&self.url))?;
        // A viewer that is gone times the flush out; the battle is lost, not the run.
        stream.flush_with_timeout(Duration::from_secs(10)).ok();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_sim::rollout::{play_episode, BlueKind};

    fn episode(seed: u64, sets: &[String]) -> (f32, Recording) {
        let sc = swarm_sim::scenario_from("v4", "paper", None, sets).unwrap();
        let (summary, rec) = play_episode(&sc, BlueKind::Expert, 0, seed, true).unwrap();
        (summary.ret, rec.unwrap())
    }

    #[test]
    fn the_rewards_sum_to_the_return_the_env_reports() {
        let mut outcomes = std::collections::BTreeSet::new();
        // The paper's profile has no kill or win bonus and no death penalty: give them
        // values too.
        let bonuses = [
            "reward.kill_bonus=3".to_string(),
            "reward.death_penalty=5".into(),
            "reward.win_bonus=7".into(),
        ];
        for sets in [&[][..], &bonuses[..]] {
            for seed in 0..10 {
                let (ret, rec) = episode(seed, sets);
                let sum: f32 = rewards(&rec).iter().sum();
                assert_eq!(sum, ret, "seed {seed} {sets:?}");
                outcomes.insert(rec.outcome.map(|o| o.name()));
            }
        }
        // Won episodes (the win bonus) among them, lost and drawn ones too.
        assert!(outcomes.len() >= 3, "{outcomes:?}");
        assert!(outcomes.contains(&Some("win")), "{outcomes:?}");
    }

    #[test]
    fn a_recording_of_the_wrong_shape_is_refused_by_name() {
        let (_, mut rec) = episode(1, &[]);
        assert!(check(&rec).is_ok());
        rec.frames[3].hits.push([0, 99]);
        assert!(check(&rec).unwrap_err().contains("robot [0, 99]"));
        rec.frames[2].robots.pop();
        assert!(check(&rec).unwrap_err().starts_with("frame 2 has 7 robots"));
        rec.frames.clear();
        assert!(check(&rec).is_err());
    }
}
