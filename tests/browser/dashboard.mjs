// Browser test of the dashboard: the real release binary (`swarm serve` on a free
// loopback port, a fresh data folder) driven in Debian's headless Chromium through
// playwright-core. Checks: every page loads with no console errors; the fallback keeps
// the API's JSON 404; a bad override shows the API's message at its field; a run
// launched from the form appears and its row progresses; its curve grows over the
// WebSocket; the live view of a battle draws robots (pixels and the draw counter);
// a replay plays, steps, scrubs to a chosen step and jumps from its event log; the
// Why panel shows Q-values of a learned run's robot; the compare view draws a band for
// 3 seeds (selected runs and a group open it) and exports its CSV and a PNG; the
// side-by-side view plays two policies' replays of one layout in step; a V12 replay
// opens at its first frame. The speed of the live view (V50 at 60 fps) and of a V12
// replay's opening (under 300 ms) is measured and printed; only `--targets` (`npm run
// bench:browser`) fails on them, since a headless browser on a loaded 2-vCPU machine
// misses them by noise (docs/benchmarks.md). Screenshots go to target/screenshots/.
// Run: `cd frontend && npm run test:browser` (SWARM_BIN overrides the binary;
// CHROMIUM the browser).

import { spawn } from "node:child_process";
import { createRequire } from "node:module";
import { mkdtempSync, mkdirSync, rmSync, createWriteStream, existsSync } from "node:fs";
import { tmpdir, homedir } from "node:os";
import { join, dirname, resolve } from "node:path";
import { fileURLToPath } from "node:url";
import { createInterface } from "node:readline";

const here = dirname(fileURLToPath(import.meta.url));
const repo = resolve(here, "../..");
const require = createRequire(join(repo, "frontend/package.json"));
const { chromium } = require("playwright-core");

const targetDir = process.env.CARGO_TARGET_DIR ?? join(homedir(), ".cache/swarm-arena/target");
const BIN = process.env.SWARM_BIN ?? join(targetDir, "release/swarm");
const CHROMIUM = process.env.CHROMIUM ?? "/usr/bin/chromium";
const SHOTS = join(repo, "target/screenshots");

const failures = [];
/** `--targets`: the speed targets are checks too (a benchmark run), not only printed. */
const TARGETS = process.argv.includes("--targets");

/** A speed target: a check with `--targets`, a printed measurement without. */
function target(ok, what) {
  if (TARGETS) return check(ok, what);
  console.log(`     ${what}: ${ok ? "meets" : "misses"} its target (checked by --targets)`);
  return ok;
}

function check(ok, what) {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures.push(what);
  return ok;
}

/** Polls `fn` until it returns a truthy value or `ms` pass; returns the last value. */
async function until(fn, ms, every = 200) {
  const end = Date.now() + ms;
  let v;
  for (;;) {
    v = await fn();
    if (v || Date.now() > end) return v;
    await new Promise((r) => setTimeout(r, every));
  }
}

/** Frame times of the page's requestAnimationFrame over `count` frames: p50 and p99, ms. */
async function measureFrames(page, count = 240) {
  const t = await page.evaluate(
    (n) =>
      new Promise((ok) => {
        const d = [];
        let last = performance.now();
        const f = (now) => {
          d.push(now - last);
          last = now;
          if (d.length < n) requestAnimationFrame(f);
          else ok(d.sort((a, b) => a - b));
        };
        requestAnimationFrame(f);
      }),
    count,
  );
  const q = (p) => t[Math.min(t.length - 1, Math.floor(p * t.length))];
  return { p50: q(0.5), p99: q(0.99) };
}

for (const [path, what] of [
  [BIN, "the release binary (cargo build --release -p swarm)"],
  [CHROMIUM, "Chromium (apt-get install -y chromium)"],
]) {
  if (!existsSync(path)) {
    console.error(`missing ${what}: ${path}`);
    process.exit(2);
  }
}

const tmp = mkdtempSync(join(tmpdir(), "swarm-browser-"));
mkdirSync(SHOTS, { recursive: true });
const serverLog = createWriteStream(join(tmp, "server.log"));

// The server: its first stdout line is {"listening":"ADDR","pid":N}.
const server = spawn(BIN, ["serve", "--addr", "127.0.0.1:0", "--json", "--no-demo", "--data", join(tmp, "data")], {
  stdio: ["ignore", "pipe", "pipe"],
  env: { ...process.env, HOME: join(tmp, "home"), XDG_DATA_HOME: join(tmp, "xdg-data") },
});
server.stderr.pipe(serverLog);
const addr = await new Promise((ok, fail) => {
  const lines = createInterface({ input: server.stdout });
  const timer = setTimeout(() => fail(new Error("the server printed no address in 30 s")), 30000);
  lines.once("line", (line) => {
    clearTimeout(timer);
    ok(JSON.parse(line).listening);
    lines.on("line", (l) => serverLog.write(`${l}\n`));
  });
  server.once("exit", (code) => fail(new Error(`the server exited with ${code}`)));
});
const base = `http://${addr}`;
console.log(`server on ${base}, data in ${tmp}`);

const api = async (path, body) => {
  const r = await fetch(`${base}/api/v1${path}`, body ? { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) } : {});
  return { status: r.status, body: await r.json() };
};

let context;
let exitCode = 1;
try {
  // The fallback: JSON 404 for the API, the page for client routes, files as such.
  {
    const r404 = await fetch(`${base}/api/v1/nope`);
    const b = await r404.json();
    check(r404.status === 404 && b.error?.code === "no_route", "an unknown /api path answers the JSON 404 no_route");
    const ws404 = await fetch(`${base}/ws/nope`);
    check(ws404.status === 404 && (await ws404.json()).error?.code === "no_route", "an unknown /ws path answers the JSON 404 no_route");
    const page = await fetch(`${base}/runs/12/live`);
    check(page.status === 200 && (page.headers.get("content-type") ?? "").startsWith("text/html") && (await page.text()).includes('id="app"'), "a client route gets index.html");
    const js = await fetch(`${base}/assets/index.js`);
    check(js.status === 200 && (js.headers.get("content-type") ?? "").startsWith("text/javascript"), "the script is served as JavaScript");
    const etag = js.headers.get("etag");
    const again = await fetch(`${base}/assets/index.js`, { headers: { "if-none-match": etag ?? "" } });
    check(!!etag && again.status === 304, "an unchanged asset revalidates with 304");
    const missing = await fetch(`${base}/assets/missing.js`);
    check(missing.status === 404, "a missing asset is a 404, not the page");
  }

  const home = join(tmp, "home");
  mkdirSync(home, { recursive: true });
  context = await chromium.launchPersistentContext(join(tmp, "profile"), {
    executablePath: CHROMIUM,
    headless: true,
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run"],
    env: { ...process.env, HOME: home, XDG_CONFIG_HOME: join(tmp, "config"), XDG_CACHE_HOME: join(tmp, "cache") },
    viewport: { width: 1400, height: 950 },
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const errors = [];
  // Chromium logs every 4xx answer; the one 422 the bad override asks for is expected.
  const expected = [];
  page.on("console", (m) => {
    if (m.type() !== "error") return;
    const i = expected.findIndex((re) => re.test(m.text()));
    if (i >= 0) expected.splice(i, 1);
    else errors.push(`${page.url()}: ${m.text()}`);
  });
  page.on("pageerror", (e) => errors.push(`${page.url()}: ${e.message}`));
  page.on("requestfailed", (r) => {
    // A socket or fetch cut by leaving a page is not an error of the page.
    if (!/ERR_ABORTED/.test(r.failure()?.errorText ?? "")) errors.push(`${r.url()}: ${r.failure()?.errorText}`);
  });
  const shot = (name) => page.screenshot({ path: join(SHOTS, `${name}.png`), fullPage: true });

  // Every page loads.
  for (const [path, title] of [
    ["/", "Runs"],
    ["/runs", "Runs"],
    ["/launch", "Launch"],
    ["/battles", "Battles"],
    ["/replays", "Replays"],
  ]) {
    const before = errors.length;
    await page.goto(`${base}${path}`);
    await page.waitForLoadState("networkidle");
    const h1 = await page.textContent("h1");
    check(h1?.startsWith(title) && errors.length === before, `${path} loads (${h1}) with no console errors`);
    if (path !== "/") await shot(`page-${path.slice(1)}`);
  }

  // Launch: the API's message at the override it names.
  await page.goto(`${base}/launch`);
  await page.waitForSelector("[data-testid=run-form] select[name=method] option", { state: "attached" });
  const form = page.locator("[data-testid=run-form]");
  await form.locator("select[name=method]").selectOption("ours");
  await form.locator("input[name=scenario]").fill("v4");
  await form.locator("input[name=seed]").fill("0");
  await form.locator("input[name=episodes]").fill("400");
  await form.locator("textarea[name=overrides]").fill("train.updates_per_episode=1\ntrain.lr=-1");
  expected.push(/status of 422/);
  await form.locator("button[type=submit]").click();
  const err = await form.locator(".field-error").first();
  await err.waitFor({ timeout: 10000 });
  const errField = await err.getAttribute("data-field");
  const errText = (await err.textContent()) ?? "";
  check(errField === "overrides[1]" && /train\.lr/.test(errText) && /line 2/.test(errText), `a bad override shows the API's message at its field (${errField}: ${errText})`);
  check((await form.locator("textarea[name=overrides].invalid").count()) === 1, "the overrides box is marked invalid");
  await shot("launch-error");

  // A run launched from the form appears and its row progresses.
  await form.locator("textarea[name=overrides]").fill("train.updates_per_episode=1\ntrain.batch=4");
  await form.locator("button[type=submit]").click();
  await page.waitForURL(/\/runs/);
  const row = page.locator("tr[data-run]").first();
  await row.waitFor({ timeout: 10000 });
  const runId = Number(await row.getAttribute("data-run"));
  check(runId > 0, `the launched run #${runId} appears in the table`);
  const seen = [];
  await until(async () => {
    const t = await page.locator(`tr[data-run="${runId}"] td:nth-child(6) span`).textContent();
    const done = Number((t ?? "0/0").split("/")[0]);
    if (seen[seen.length - 1] !== done) seen.push(done);
    return seen.length >= 3 && done > 0;
  }, 60000);
  check(seen.length >= 3 && seen[seen.length - 1] > seen[0], `its row progresses without a reload (${seen.join(" -> ")} episodes)`);
  await shot("runs");

  // Sort and filter go to the server and into the URL.
  await page.click("th:has-text('seed')");
  await page.waitForURL(/sort=seed/);
  await page.selectOption("select[name=status]", "finished");
  await page.waitForURL(/status=finished/);
  const gone = await until(async () => (await page.locator(`tr[data-run="${runId}"]`).count()) === 0, 5000);
  check(gone, "sorting by seed and filtering by status finished (the running run leaves the table)");
  await page.selectOption("select[name=status]", "");
  await page.locator(`tr[data-run="${runId}"]`).waitFor({ timeout: 5000 });
  await page.selectOption("select[name=group]", "method,scenario");
  const groupRow = page.locator('tr.group[data-group="ours · v4"]');
  await groupRow.waitFor({ timeout: 5000 }).catch(() => undefined);
  check(/1 runs/.test((await groupRow.textContent().catch(() => "")) ?? ""), "grouping by method and scale gives the group ours · v4 with its run");
  await shot("runs-grouped");

  // The live view of the training run shows its episodes in progress.
  await page.goto(`${base}/runs/${runId}/live`);
  const runRobots = await until(async () => Number((await page.getAttribute("[data-testid=arena]", "data-robots")) ?? 0), 30000);
  const liveState = await page.textContent("[data-testid=live-state]");
  check(runRobots > 0 && runRobots <= 8 && /episode \d+ \(train/.test(liveState ?? ""), `the run's live view draws its v4 robots (${runRobots}; ${liveState})`);
  await shot("run-live");

  // The batch form: the API's message at its field, then a 1-cell grid queued.
  await page.goto(`${base}/launch`);
  const grid = page.locator("[data-testid=batch-form]");
  await grid.locator("input[name=seeds]").waitFor();
  await grid.locator("input[name=seeds]").fill("0");
  expected.push(/status of 422/);
  await grid.locator("button[type=submit]").click();
  const gridErr = grid.locator(".field-error").first();
  await gridErr.waitFor({ timeout: 10000 });
  check((await gridErr.getAttribute("data-field")) === "seeds", `the batch form shows the API's message at seeds (${await gridErr.textContent()})`);
  await grid.locator("input[name=seeds]").fill("1");
  await grid.locator("input[name=episodes]").fill("5");
  await grid.locator("button[type=submit]").click();
  const queued = await until(async () => (await grid.locator(".result").textContent()) ?? "", 10000);
  const batchId = Number(/Batch (\d+)/.exec(queued)?.[1] ?? 0);
  check(batchId > 0 && /1 runs queued/.test(queued), `a 1-cell batch is queued from the grid form (${queued})`);
  if (batchId) {
    await api(`/batches/${batchId}/stop`, {});
    // A stopped batch's yardsticks job keeps the one compute slot for minutes: delete the batch.
    await fetch(`${base}/api/v1/batches/${batchId}`, { method: "DELETE" });
  }

  // The run's curve grows over /ws/runs/{id}.
  await page.goto(`${base}/runs`);
  await page.click(`tr[data-run="${runId}"] a[href="/runs/${runId}"]`);
  await page.waitForSelector("[data-testid=curve] canvas");
  const points = async () => Number((await page.getAttribute("[data-testid=curve]", "data-points")) ?? 0);
  const p0 = await until(points, 10000);
  const p1 = await until(async () => ((await points()) > p0 ? points() : 0), 20000);
  check(p0 > 0 && p1 > p0, `the learning curve grows over the WebSocket (${p0} -> ${p1} points)`);
  await shot("run");

  // The live view of a battle draws robots.
  await page.goto(`${base}/battles`);
  const bform = page.locator("[data-testid=battle-form]");
  await bform.locator("select[name=blue]").waitFor();
  await bform.locator("select[name=blue]").selectOption("expert");
  await bform.locator("input[name=scenario]").fill("v12");
  await bform.locator("input[name=episodes]").fill("2");
  await bform.locator("button[type=submit]").click();
  await page.waitForURL(/\/battles\/\d+\/live/);
  const drawn = async () => Number((await page.getAttribute("[data-testid=arena]", "data-drawn")) ?? 0);
  const robots = await until(async () => Number((await page.getAttribute("[data-testid=arena]", "data-robots")) ?? 0), 30000);
  check(robots === 24, `the live view draws the 24 robots of v12 (${robots})`);
  const d0 = await drawn();
  await page.waitForTimeout(1000);
  const d1 = await drawn();
  check(d1 - d0 > 30, `it animates (${d1 - d0} frames drawn in 1 s)`);
  const colours = await page.evaluate(() => {
    const c = document.querySelector("[data-testid=arena]");
    const px = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let blue = 0;
    let red = 0;
    for (let i = 0; i < px.length; i += 4) {
      const [r, g, b] = [px[i], px[i + 1], px[i + 2]];
      if (Math.abs(r - 0x3b) < 8 && Math.abs(g - 0x82) < 8 && Math.abs(b - 0xf6) < 8) blue++;
      if (Math.abs(r - 0xef) < 8 && Math.abs(g - 0x44) < 8 && Math.abs(b - 0x44) < 8) red++;
    }
    return { blue, red };
  });
  check(colours.blue > 200 && colours.red > 200, `the arena has blue and red robots in its pixels (${colours.blue} blue, ${colours.red} red)`);
  const v12 = await measureFrames(page);
  console.log(`     live v12 frame times: p50 ${v12.p50.toFixed(1)} ms, p99 ${v12.p99.toFixed(1)} ms (headless)`);
  await page.locator(".toolbar input[type=checkbox]").nth(2).check();
  await page.waitForTimeout(300);
  await shot("live");

  // V50 (100 robots), sectors and labels on: the live view still draws at 60 fps.
  const big = await api("/battles", { scenario: "v50", blue: "expert", seed: 0, episodes: 1, pace: true });
  await page.goto(`${base}/battles/${big.body.id}/live`);
  const robots50 = await until(async () => Number((await page.getAttribute("[data-testid=arena]", "data-robots")) ?? 0), 60000);
  await page.locator(".toolbar input[type=checkbox]").nth(2).check();
  const v50 = await measureFrames(page);
  check(robots50 === 100, `the live view of v50 draws 100 robots (${robots50})`);
  target(v50.p50 < 18, `the live view of v50 draws at 60 fps (p50 ${v50.p50.toFixed(1)} ms, p99 ${v50.p99.toFixed(1)} ms)`);
  await shot("live-v50");
  await api(`/battles/${big.body.id}/stop`, {});

  // A replay plays, steps, scrubs and jumps from its event log.
  const list = await until(async () => {
    const r = await api(`/replays?run=${runId}`);
    return r.status === 200 && r.body.items.length ? r.body : null;
  }, 30000);
  check(!!list, `the run saved replays (${list ? list.total : "none"})`);
  if (list) {
    const chosen = list.items[list.items.length - 1];
    const replayId = chosen.id;
    // A chosen step inside the episode (a training episode may end before its limit).
    const target = Math.min(120, chosen.steps - 2);
    await page.goto(`${base}/replays?run=${runId}`);
    await page.click(`tr[data-replay="${replayId}"] a`);
    await page.waitForSelector("[data-testid=timeline]");
    const frame = async () => Number((await page.getAttribute("[data-testid=arena]", "data-frame")) ?? -1);
    check((await frame()) === 0, "the replay opens at its first frame");
    await page.click("[data-testid=play]");
    const moved = await until(async () => ((await frame()) > 3 ? frame() : 0), 5000);
    check(moved > 3, `it plays (frame ${moved} after play)`);
    await page.click("[data-testid=play]");
    const paused = await frame();
    await page.waitForTimeout(400);
    check((await frame()) === paused, "pause holds the frame");
    await page.locator("[data-testid=timeline]").evaluate((el, step) => {
      el.value = String(step);
      el.dispatchEvent(new Event("input", { bubbles: true }));
    }, target);
    await page.waitForTimeout(200);
    const where = await page.textContent("[data-testid=where]");
    check((await frame()) === target && (where ?? "").startsWith(`step ${target} /`), `the timeline scrubs to step ${target} (${where})`);
    await page.getByRole("button", { name: "step ▶" }).click();
    await page.waitForTimeout(100);
    check((await frame()) === target + 1, "step moves one frame on");
    const ev = page.locator("[data-testid=events] li.launch, [data-testid=events] li.switch").first();
    if ((await ev.count()) > 0) {
      const at = Number(await ev.getAttribute("data-frame"));
      await ev.click();
      await page.waitForTimeout(100);
      check((await frame()) === at, `an event of the log jumps to its frame (${at})`);
    } else {
      check(false, "the event log has switches or launches");
    }

    // The Why panel: click blue robot 0 where the renderer drew it.
    const rec = (await api(`/replays/${replayId}`)).body;
    const hasDecisions = rec.frames.some((f) => (f.decisions ?? []).length > 0);
    check(hasDecisions, "a learned run's replay carries decisions");
    const box = await page.locator("[data-testid=arena]").boundingBox();
    const r0 = rec.frames[await frame()].robots[0];
    const pad = 18; // PAD_CSS of the renderer
    const scale = Math.min((box.width - 2 * pad) / rec.map.width, (box.height - 2 * pad) / rec.map.height);
    await page.mouse.click(box.x + box.width / 2 + r0.x * scale, box.y + box.height / 2 - r0.y * scale);
    await page.waitForTimeout(200);
    const bars = await page.locator("[data-testid=qbars] .qbar").count();
    check(!hasDecisions || bars === 4, `the Why panel shows B0's Q-value per macro-action (${bars} bars)`);
    await shot("replay");
  }

  // Compare: a group of 3 seeds of one method on v4 shows a band, and its CSV has a row per bucket.
  await api(`/runs/${runId}/stop`, {});
  const cmpRuns = [];
  for (const seed of [0, 1, 2]) {
    const r = await api("/runs", { method: "no_edm", scenario: "v4", seed, episodes: 10, overrides: ["train.updates_per_episode=1", "train.batch=4"] });
    check(r.status === 201, `compare run ${seed} queued (${r.status})`);
    cmpRuns.push(r.body.id);
  }
  const allDone = await until(async () => {
    const rs = await Promise.all(cmpRuns.map((id) => api(`/runs/${id}`)));
    return rs.every((r) => r.body.status === "finished") ? rs.map((r) => r.body) : null;
  }, 180000, 500);
  check(!!allDone, `the 3 compare runs finished (${allDone ? allDone.map((r) => r.episodes_done).join(", ") : "not all"} episodes)`);
  await page.goto(`${base}/runs?method=no_edm`);
  // Two ticked runs -> the compare view of those runs.
  for (const id of cmpRuns.slice(0, 2)) await page.locator(`tr[data-run="${id}"] input[name=pick]`).check();
  await page.click("[data-testid=compare-selected]");
  await page.waitForURL(/\/compare\?runs=/);
  const picked = page.locator("[data-testid=compare-chart]").first();
  await picked.locator("canvas").waitFor({ timeout: 10000 });
  const pickedLegend = (await picked.locator(".u-legend").textContent()) ?? "";
  check(new URL(page.url()).searchParams.get("runs") === cmpRuns.slice(0, 2).join(",") && /no_edm \(2 seeds\)/.test(pickedLegend), `two selected runs open the compare view of those runs (${new URL(page.url()).search}; ${pickedLegend.trim()})`);
  await page.goto(`${base}/runs?method=no_edm`);
  await page.selectOption("select[name=group]", "method,scenario");
  const cmpLink = page.locator('tr.group[data-group="no_edm · v4"] a[data-testid=compare-group]');
  await cmpLink.waitFor({ timeout: 10000 });
  await cmpLink.click();
  await page.waitForURL(/\/compare\?method=no_edm&scenario=v4/);
  const chart = page.locator("[data-testid=compare-chart]").first();
  await chart.locator("canvas").waitFor({ timeout: 10000 });
  const chartBands = Number(await chart.getAttribute("data-bands"));
  // Band pixels: the fill is no_edm's colour rgb(23,190,207) at alpha 0.18 on the transparent plot canvas.
  const bandPx = await chart.evaluate((el) => {
    const c = el.querySelector("canvas");
    const px = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < px.length; i += 4) if (px[i + 3] > 25 && px[i + 3] < 70 && Math.abs(px[i] - 23) < 12 && Math.abs(px[i + 1] - 190) < 12 && Math.abs(px[i + 2] - 207) < 12) n++;
    return n;
  });
  check(chartBands === 1 && bandPx > 500, `the compare view draws a band across the 3 seeds (${chartBands} band, ${bandPx} band pixels)`);
  const [dl] = await Promise.all([page.waitForEvent("download"), page.click("[data-testid=export-csv]")]);
  const csvText = (await import("node:fs")).readFileSync(await dl.path(), "utf8");
  const csvRows = csvText.trim().split("\n");
  const done = allDone ? Math.max(...allDone.map((r) => r.episodes_done)) : 0;
  const body = csvRows.slice(1).map((l) => l.split(","));
  const bandOk = body.every((c) => c[0] === "no_edm" && c[1] === "v4" && c[6] === "3" && Number(c[8]) <= Number(c[7]) && Number(c[7]) <= Number(c[9]));
  check(csvRows[0] === "method,scenario,metric,band,bucket_width,episode,n,mean,lo,hi" && body.length === done && bandOk, `the CSV export has a row per episode bucket with n=3 and lo <= mean <= hi (${body.length} rows for ${done} episodes)`);
  const [pngDl] = await Promise.all([page.waitForEvent("download"), page.click("[data-testid=export-png]")]);
  const png = (await import("node:fs")).readFileSync(await pngDl.path());
  await pngDl.saveAs(join(SHOTS, "compare-export.png"));
  check(png.subarray(1, 4).toString() === "PNG" && png.length > 5000 && /\.png$/.test(pngDl.suggestedFilename()), `the chart exports as PNG (${pngDl.suggestedFilename()}, ${png.length} bytes)`);
  await page.selectOption("select[name=band]", "ci");
  await page.waitForTimeout(200);
  await shot("compare");

  // A batch's yardsticks and bounds on its compare panels: those of the game without EDM
  // (`_sync`) only beside no_edm, as in the report's figures. The batch is routed (its report and
  // its runs list: the no_edm runs, one of them also as smarl) so that no yardsticks job runs.
  const yards = ["random", "chase", "rule", "chase_sync", "rule_sync"].map((name, i) => ({ name, scenario: "v4", win_rate: 0.1 * (i + 1), return: -50 + 10 * i }));
  const fakeRow = { kind: "method", method: "no_edm", scenario: "v4", seeds: 3, return_mean: 1, return_std: 2, train_minutes_mean: 1, train_minutes_std: 0, win_rate_mean: 0.26, win_rate_std: 0.05 };
  const ownDiff = { method: "no_edm", yardstick: "chase_sync", kind: "method", scenario: "v4", seeds: 3, layouts: 100, win_rate_diff: -0.122, ci_low: -0.212, ci_high: -0.046, excludes_zero: true };
  const fakeReport = { rows: [fakeRow], differences: [], own_game_differences: [ownDiff], yardsticks: yards, bounds: [{ name: "bound", scenario: "v4", tries: 4, win_rate: 0.42 }, { name: "bound_sync", scenario: "v4", tries: 4, win_rate: 0.83 }], cells: 4, cells_done: 4, files: [] };
  const batchRuns = [...allDone, { ...allDone[0], method: "smarl" }];
  await page.route(/\/api\/v1\/batches\/999999\/report$/, (r) => r.fulfill({ json: fakeReport }));
  await page.route(/\/api\/v1\/runs\?batch=999999/, (r) => r.fulfill({ json: { items: batchRuns, total: batchRuns.length, limit: 500, offset: 0 } }));
  await page.goto(`${base}/compare?batch=999999&metric=win`);
  await page.locator("[data-testid=compare-chart] canvas").nth(1).waitFor({ timeout: 10000 });
  const refsOf = async (figure) => Number(await page.locator(`[data-testid=compare-chart][data-figure="${figure}"]`).getAttribute("data-refs"));
  const fig3Legend = (await page.locator('[data-testid=compare-chart][data-figure="3"] .u-legend').textContent()) ?? "";
  check((await refsOf(2)) === 4 && (await refsOf(3)) === 7 && /chase_sync 40/.test(fig3Legend) && /bound_sync 83/.test(fig3Legend), `the sync yardsticks are drawn beside no_edm only (Fig. 2: ${await refsOf(2)} lines, Fig. 3: ${await refsOf(3)}; ${fig3Legend.trim()})`);
  const ownCellText = (await page.locator('tr[data-row="no_edm|v4"] td[data-own="chase|chase_sync"]').textContent({ timeout: 5000 })) ?? "";
  check(ownCellText === "-12.2 [-21.2, -4.6] vs chase_sync", `Table II reads no_edm against always chase of its own game (${ownCellText})`);
  await page.unrouteAll();

  // Side by side: two policies on one layout and seed, one timeline for both arenas.
  await page.goto(`${base}/side-by-side?a=expert&b=rule&scenario=v4&seed=3`);
  await page.locator("[data-testid=sbs-form] button[type=submit]").click();
  await page.waitForSelector("[data-testid=sbs-stage] [data-testid=timeline]", { timeout: 60000 });
  const sbsFrames = async () => page.$$eval("[data-testid=sbs-stage] [data-testid=arena]", (cs) => cs.map((c) => Number(c.dataset.frame ?? -1)));
  const sbsNote = (await page.textContent("[data-testid=sbs-note]")) ?? "";
  check((await sbsFrames()).length === 2 && /the same layout and start/.test(sbsNote), `the side-by-side view shows two arenas of one layout (${sbsNote})`);
  const sbsUrl = new URL(page.url());
  const sbsBattles = (sbsUrl.searchParams.get("battles") ?? "").split(",").map(Number);
  const sbsInfo = await Promise.all(sbsBattles.map((id) => api(`/replays?battle=${id}`)));
  const shortest = Math.min(...sbsInfo.map((r) => r.body.items[0]?.steps ?? 0));
  const sbsTarget = Math.max(1, Math.min(40, shortest - 2));
  await page.locator("[data-testid=sbs-stage] [data-testid=timeline]").evaluate((el, step) => {
    el.value = String(step);
    el.dispatchEvent(new Event("input", { bubbles: true }));
  }, sbsTarget);
  await page.waitForTimeout(200);
  const scrubbed = await sbsFrames();
  const whereL = await page.textContent("[data-testid=where-left]");
  const whereR = await page.textContent("[data-testid=where-right]");
  check(scrubbed.every((f) => f === sbsTarget) && whereL === `step ${sbsTarget}` && whereR === `step ${sbsTarget}`, `scrubbing shows step ${sbsTarget} in both arenas (${scrubbed.join(", ")}; ${whereL} | ${whereR})`);
  await page.getByRole("button", { name: "step ▶" }).click();
  await page.waitForTimeout(100);
  check((await sbsFrames()).every((f) => f === sbsTarget + 1), "step moves both arenas one frame on");
  await page.click("[data-testid=sbs-stage] [data-testid=play]");
  await page.waitForTimeout(600);
  await page.click("[data-testid=sbs-stage] [data-testid=play]");
  const playedF = await sbsFrames();
  check(playedF[0] > sbsTarget + 1 && playedF[0] === playedF[1], `they play in step (${playedF.join(", ")} after play and pause)`);
  await shot("side-by-side");

  // How long a replay of a V12 episode takes to open: navigation to its first frame drawn.
  const v12Battles = await Promise.all(["random", "expert"].map((blue) => api("/battles", { scenario: "v12", blue, seed: 5, episodes: 1, pace: false })));
  const v12Replays = await until(async () => {
    const rs = await Promise.all(v12Battles.map((b) => api(`/replays?battle=${b.body.id}`)));
    return rs.every((r) => r.body.items?.length) ? rs.map((r) => r.body.items[0]) : null;
  }, 60000, 300);
  if (check(!!v12Replays, "the V12 battles saved their replays")) {
    const longest = v12Replays.sort((a, b) => b.steps - a.steps)[0];
    const times = [];
    for (let i = 0; i < 3; i++) {
      await page.goto(`${base}/replays/${longest.id}`);
      await page.waitForSelector("[data-testid=arena][data-first-frame-ms]", { timeout: 10000 });
      times.push(Number(await page.getAttribute("[data-testid=arena]", "data-first-frame-ms")));
    }
    console.log(`     replay open (${longest.steps}-step V12 episode, ${(longest.raw_bytes / 1024).toFixed(0)} KiB raw): navigation to first frame ${times.map((t) => t.toFixed(0)).join(", ")} ms`);
    check(longest.steps >= 250, `the longest V12 replay opened has at least 250 steps (${longest.steps})`);
    target(Math.max(...times) < 300, `a ${longest.steps}-step V12 replay opens in under 300 ms (worst of 3: ${Math.max(...times).toFixed(0)} ms)`);
  }

  check(errors.length === 0, `no console errors on any page${errors.length ? `:\n  ${errors.join("\n  ")}` : ""}`);
  await api(`/runs/${runId}/stop`, {});
  exitCode = failures.length ? 1 : 0;
} catch (e) {
  console.error(e);
  failures.push(String(e));
} finally {
  await context?.close().catch(() => undefined);
  server.kill("SIGINT");
  await until(() => server.exitCode !== null, 15000);
  if (server.exitCode === null) server.kill("SIGKILL");
  if (failures.length) console.log(`\n${failures.length} failed; server log: ${join(tmp, "server.log")}`);
  else rmSync(tmp, { recursive: true, force: true });
  console.log(`screenshots in ${SHOTS}`);
  process.exit(exitCode);
}
