//! A batch of B envs stepped in parallel across cores with one call. Each env is
//! independent and seeded, so results do not depend on the thread count.

use crate::env::{Env, EnvOptions, StepOutput};
use crate::macro_action::MacroAction;
use crate::state::Scenario;
use crate::SimError;
use rayon::prelude::*;
use std::sync::Arc;

pub struct BatchEnv {
    envs: Vec<Env>,
    outputs: Vec<StepOutput>,
    /// None with one thread: the batch steps on the caller's thread, without handing
    /// every call to a pool worker and waiting for it.
    pool: Option<rayon::ThreadPool>,
    /// With auto-reset, env k's e-th episode uses seed `mix(base, k, e)`.
    auto_reset: Option<u64>,
    episodes: Vec<u64>,
}

/// A seed for episode `e` of env `k` from a base seed (SplitMix64 finaliser).
pub fn episode_seed(base: u64, k: u64, e: u64) -> u64 {
    let mut z =
        base ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ e.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl BatchEnv {
    /// `b` envs of one scenario on a pool of `threads` threads.
    pub fn new(
        scenario: Arc<Scenario>,
        opts: EnvOptions,
        b: usize,
        threads: usize,
    ) -> Result<Self, SimError> {
        if b == 0 {
            return Err(SimError::Scenario("a batch needs at least one env".into()));
        }
        let pool = if threads <= 1 {
            None
        } else {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| {
                        SimError::Scenario(format!("cannot start {threads} threads: {e}"))
                    })?,
            )
        };
        let envs = (0..b)
            .map(|_| Env::new(scenario.clone(), opts))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(BatchEnv {
            outputs: vec![StepOutput::default(); b],
            envs,
            pool,
            auto_reset: None,
            episodes: vec![0; b],
        })
    }

    /// Resets every env at the end of its episode with a seed derived from `base`.
    pub fn with_auto_reset(mut self, base: u64) -> Self {
        self.auto_reset = Some(base);
        self
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    pub fn envs_mut(&mut self) -> &mut [Env] {
        &mut self.envs
    }

    /// Resets env k with `seeds[k]`.
    pub fn reset(&mut self, seeds: &[u64]) -> Result<(), SimError> {
        if seeds.len() != self.envs.len() {
            return Err(SimError::Scenario(format!(
                "{} seeds for {} envs",
                seeds.len(),
                self.envs.len()
            )));
        }
        let envs = &mut self.envs;
        let reset = || {
            envs.par_iter_mut()
                .zip(seeds)
                .try_for_each(|(env, &s)| env.reset(s).map(|_| ()))
        };
        match &self.pool {
            Some(pool) => pool.install(reset),
            None => self
                .envs
                .iter_mut()
                .zip(seeds)
                .try_for_each(|(env, &s)| env.reset(s).map(|_| ())),
        }
    }

    /// Resets env k with the auto-reset seed of its first episode.
    pub fn reset_all(&mut self, base: u64) -> Result<(), SimError> {
        let seeds: Vec<u64> = (0..self.envs.len() as u64)
            .map(|k| episode_seed(base, k, 0))
            .collect();
        self.episodes.iter_mut().for_each(|e| *e = 0);
        self.reset(&seeds)
    }

    /// Steps every env once, in parallel. `decisions` has one slice per env, or is empty
    /// when no team takes decisions (expert against expert). Returns each env's output;
    /// with auto-reset, an env whose episode ended has already been reset (its next
    /// observation is `envs()[k].observation()`).
    pub fn step(
        &mut self,
        decisions: &[Vec<Option<MacroAction>>],
    ) -> Result<&[StepOutput], SimError> {
        if !decisions.is_empty() && decisions.len() != self.envs.len() {
            return Err(SimError::Decision(format!(
                "{} decision lists for {} envs",
                decisions.len(),
                self.envs.len()
            )));
        }
        let auto = self.auto_reset;
        let envs = &mut self.envs;
        let outputs = &mut self.outputs;
        let episodes = &mut self.episodes;
        let step_one =
            |(k, ((env, out), episode)): (usize, ((&mut Env, &mut StepOutput), &mut u64))| {
                let d: &[Option<MacroAction>] = decisions.get(k).map_or(&[], |v| v.as_slice());
                env.step_into(d, out)?;
                if let (true, Some(base)) = (out.done, auto) {
                    *episode += 1;
                    env.reset(episode_seed(base, k as u64, *episode))?;
                }
                Ok::<(), SimError>(())
            };
        match &self.pool {
            Some(pool) => pool.install(|| {
                envs.par_iter_mut()
                    .zip(outputs.par_iter_mut())
                    .zip(episodes.par_iter_mut())
                    .enumerate()
                    .try_for_each(step_one)
            })?,
            None => envs
                .iter_mut()
                .zip(outputs.iter_mut())
                .zip(episodes.iter_mut())
                .enumerate()
                .try_for_each(step_one)?,
        }
        Ok(&self.outputs)
    }
}
