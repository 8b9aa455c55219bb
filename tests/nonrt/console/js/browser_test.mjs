// The console clicked through a run in Debian's Chromium (playwright-core, no browser download):
// choose a scenario, see a start without a participant refused, enter one, start, see the core's
// heartbeat advance and the plots update, e-stop (the core shows it latched), stop. Screenshots
// go to $DRIVESIM_SCREENSHOT_DIR and their paths are printed. The browser reaches nothing but
// the console on 127.0.0.1 (host resolution mapped away, every other request aborted).
import { chromium } from 'playwright-core';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

const bin = process.env.DRIVESIM_BIN_DIR;
const shots = process.env.DRIVESIM_SCREENSHOT_DIR || path.join(process.cwd(), 'screenshots');
fs.mkdirSync(shots, { recursive: true });
const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'drivesim-console-browser-'));
const instance = `br${process.pid}`;
const saved = [];
const t0 = Date.now();
const elapsed = () => ((Date.now() - t0) / 1000).toFixed(1);

const consoleProc = spawn(`${bin}/drivesim-console`,
  ['--listen', '127.0.0.1:0', '--instance', instance, '--runs', path.join(tmp, 'runs')],
  { stdio: ['ignore', 'pipe', 'pipe'] });
let consoleOut = '';
consoleProc.stdout.on('data', (d) => { consoleOut += d; });
consoleProc.stderr.on('data', (d) => { consoleOut += d; });

async function waitFor(what, fn, timeoutMs = 15000) {
  const end = Date.now() + timeoutMs;
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() > end) throw new Error(`timed out waiting for ${what}`);
    await new Promise((r) => setTimeout(r, 100));
  }
}

let context;
let page;
let status = 0;
try {
  const port = await waitFor('the console to listen', () => {
    const m = consoleOut.match(/listening on http:\/\/127\.0\.0\.1:(\d+)\//);
    return m && Number(m[1]);
  });
  const origin = `http://127.0.0.1:${port}`;
  context = await chromium.launchPersistentContext(path.join(tmp, 'profile'), {
    executablePath: '/usr/bin/chromium',
    headless: true,
    viewport: { width: 1400, height: 1050 },
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
           '--disable-background-networking', '--disable-component-update', '--disable-sync',
           '--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1'],
  });
  await context.route('**/*', (route) =>
    route.request().url().startsWith(origin + '/') ? route.continue() : route.abort());
  page = context.pages()[0] || await context.newPage();
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(String(e)));
  await page.goto(origin + '/');
  await waitFor('the scenario list', async () => (await page.locator('#scenario option').count()) > 0);
  await page.selectOption('#scenario', 'demo.toml');
  const plotsLoaded = await waitFor('the plots module', async () => page.evaluate(() => document.body.dataset.plots));
  console.log(`[${elapsed()} s] page loaded; plots: ${plotsLoaded}`);

  // A start without a participant is refused with the rule.
  await page.click('#start');
  await waitFor('the refusal', async () => (await page.textContent('#reply')).includes("field 'participant': required"));
  console.log(`[${elapsed()} s] refused: ${await page.textContent('#reply')}`);

  await page.fill('#participant', 'P-browser');
  await page.fill('#notes', 'browser test: start, e-stop, stop');
  const idle = path.join(shots, 'console-idle.png');
  await page.screenshot({ path: idle, fullPage: true });
  saved.push(idle);

  await page.click('#start');
  await waitFor('the start reply', async () => (await page.textContent('#reply')).includes('started'));
  const coreRow = page.locator('tr[data-name="drivesim-core"]');
  await waitFor('the core alive', async () => (await coreRow.getAttribute('data-state')) === 'alive');
  const hb1 = Number(await coreRow.getAttribute('data-heartbeat'));
  const hb2 = await waitFor('the heartbeat to advance', async () => {
    const h = Number(await coreRow.getAttribute('data-heartbeat'));
    return h > hb1 && h;
  });
  const s1 = Number(await page.getAttribute('#plot-info', 'data-samples'));
  await page.waitForTimeout(4000);  // let the plots fill
  const s2 = Number(await page.getAttribute('#plot-info', 'data-samples'));
  if (!(s2 > s1)) throw new Error(`plot samples did not advance (${s1} -> ${s2})`);
  console.log(`[${elapsed()} s] core heartbeat ${hb1} -> ${hb2}; plot samples ${s1} -> ${s2}`);
  const running = path.join(shots, 'console-running.png');
  await page.screenshot({ path: running, fullPage: true });
  saved.push(running);

  await page.click('#estop');
  await waitFor('the e-stop reply', async () => (await page.textContent('#reply')).includes('e-stop sent'));
  await waitFor('the core to show the e-stop latched',
    async () => ((await coreRow.textContent()) || '').includes('e-stop latched'));
  await page.waitForTimeout(1500);
  console.log(`[${elapsed()} s] e-stop latched in the core; badge visible: ${await page.isVisible('#estop-badge')}`);
  const estop = path.join(shots, 'console-estop.png');
  await page.screenshot({ path: estop, fullPage: true });
  saved.push(estop);

  await page.click('#stop');
  await waitFor('the run stopped', async () => (await page.textContent('#run-badge')) === 'run stopped');
  const runs = fs.readdirSync(path.join(tmp, 'runs'));
  const runJson = JSON.parse(fs.readFileSync(path.join(tmp, 'runs', runs[0], 'run.json'), 'utf8'));
  if (runJson.participant !== 'P-browser' || runJson.state !== 'stopped')
    throw new Error(`run.json: ${JSON.stringify(runJson)}`);
  console.log(`[${elapsed()} s] run ${runs[0]} stopped; run.json participant ${runJson.participant}, ` +
              `events ${runJson.events.map((e) => e.operator).join(',')}`);
  const stopped = path.join(shots, 'console-stopped.png');
  await page.screenshot({ path: stopped, fullPage: true });
  saved.push(stopped);
  if (pageErrors.length) throw new Error(`errors on the page: ${pageErrors.join('; ')}`);
  console.log('browser test: passed');
} catch (e) {
  status = 1;
  console.error(`browser test FAILED: ${e.message}`);
  if (page) {
    const f = path.join(shots, 'console-failure.png');
    await page.screenshot({ path: f, fullPage: true }).catch(() => {});
    saved.push(f);
  }
  console.error('console output:\n' + consoleOut);
} finally {
  if (context) await context.close().catch(() => {});
  consoleProc.kill('SIGTERM');
  await new Promise((r) => { consoleProc.on('exit', r); setTimeout(r, 8000); });
  fs.rmSync(tmp, { recursive: true, force: true });
  for (const s of saved) console.log(`screenshot: ${s}`);
}
process.exit(status);
