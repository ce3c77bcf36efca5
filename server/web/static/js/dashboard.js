// The admins' dashboard: live sessions (polled every second), the episode browser with its
// control-source timeline and review controls, and the trends. Everything comes from the REST
// API with the key kept in localStorage (credentials.js); `#key=...&episode=...` in the URL
// fragment sets the key and opens an episode, then is wiped from the address bar.
import { apiFetch, apiKey, setApiKey } from './credentials.js';

// One colour per control source: the timeline, its legend and the tests read these.
export const SOURCE_COLOURS = {
  human: '#3fa7ff',
  'human:correction': '#ff9f1c',
  'policy:grasp': '#2ec27e',
  'policy:task': '#9b59ff',
  'policy:hand': '#e84393',
  hold: '#7a7f87',
};
const EVENT_COLOUR = '#ffffff';
const INTERVENTION_COLOUR = '#ff4d4d';
const SPAN_COLOUR = '#ffd43b';
const PAGE = 50;

const state = { ready: false, error: null, episode: null, review: null, saved: 0, cursor: null };
window.dashboard = state;
const $ = (id) => document.getElementById(id);

async function getJson(url, options = {}) {
  const response = await apiFetch(url, options);
  const body = response.status === 204 ? null : await response.json();
  if (!response.ok) throw new Error(`${response.status}: ${body && body.detail}`);
  return body;
}

function cell(row, text) {
  const td = document.createElement('td');
  td.textContent = text === null || text === undefined ? '-' : String(text);
  row.appendChild(td);
  return td;
}

const fixed = (value, digits = 2) => (value === null || value === undefined ? null
  : Number(value).toFixed(digits));

// ----------------------------------------------------------------------------- live sessions

async function refreshLive() {
  if (!apiKey()) return;
  try {
    const page = await getJson('/api/v1/live');
    const rows = $('live-rows');
    rows.replaceChildren();
    for (const s of page.items) {
      const row = document.createElement('tr');
      row.dataset.session = s.id;
      cell(row, s.id.slice(0, 8));
      cell(row, s.operator);
      cell(row, s.task);
      cell(row, s.mode);
      cell(row, s.status);
      const control = cell(row, s.control_source ? `${s.control_source} (${s.control_trigger})`
        : null);
      if (s.control_source) control.style.color = SOURCE_COLOURS[s.control_source] || '';
      cell(row, fixed(s.switch_prob));
      cell(row, fixed(s.latency_ms ?? (s.loop && s.loop.latency_ms_p50), 1));
      cell(row, fixed(s.loop && s.loop.tick_ms_p99, 1));
      cell(row, s.loop ? s.loop.overruns : s.loop_overruns);
      rows.appendChild(row);
    }
  } catch (error) {
    $('who').textContent = `live: ${error.message}`;
  }
}

// ----------------------------------------------------------------------------- episodes

function filterQuery() {
  const query = new URLSearchParams({ limit: String(PAGE), excluded: $('f-excluded').value });
  for (const [name, id] of [['operator', 'f-operator'], ['task', 'f-task'], ['tags', 'f-tags'],
    ['quality_flags', 'f-flag']]) {
    const value = $(id).value.trim();
    if (value) query.set(name, value);
  }
  return query;
}

async function loadEpisodes(more = false) {
  const query = filterQuery();
  if (more && state.cursor) query.set('cursor', state.cursor);
  const page = await getJson(`/api/v1/episodes?${query}`);
  const rows = $('episode-rows');
  if (!more) rows.replaceChildren();
  for (const e of page.items) {
    const row = document.createElement('tr');
    row.className = 'episode';
    row.dataset.episode = e.id;
    cell(row, new Date(e.started_at).toLocaleString());
    cell(row, e.session_id.slice(0, 8));
    cell(row, e.task);
    cell(row, e.mode);
    cell(row, e.status);
    cell(row, e.steps);
    cell(row, e.tags.join(', '));
    cell(row, e.quality_flags.join(', '));
    row.addEventListener('click', () => openEpisode(e.id));
    rows.appendChild(row);
  }
  state.cursor = page.next_cursor;
  $('more').hidden = !page.next_cursor;
}

function drawTimeline(detail, events, review) {
  const canvas = $('timeline');
  const context = canvas.getContext('2d');
  const width = canvas.width;
  context.clearRect(0, 0, width, canvas.height);
  const steps = Math.max(detail.steps, 1,
    ...detail.control_segments.map((s) => s.end_step ?? s.start_step + 1));
  const x = (step) => Math.round((step / steps) * width);
  // The control sources: the top band, one rectangle per segment.
  for (const segment of detail.control_segments) {
    const end = segment.end_step ?? detail.steps;
    context.fillStyle = SOURCE_COLOURS[segment.source] || '#444';
    context.fillRect(x(segment.start_step), 8, Math.max(1, x(end) - x(segment.start_step)), 36);
  }
  // Events: ticks above the band; take-overs and failures (interventions) in red, tall.
  for (const event of events) {
    if (event.step === null) continue;
    const intervention = event.kind === 'takeover' || event.kind === 'failure'
      || (event.kind === 'control' && String(event.payload.trigger || '').startsWith('takeover'));
    context.fillStyle = intervention ? INTERVENTION_COLOUR : EVENT_COLOUR;
    context.fillRect(Math.min(x(event.step), width - 2), 0, 2, intervention ? 48 : 8);
  }
  // The reviewers' spans: a band below.
  context.fillStyle = SPAN_COLOUR;
  for (const span of review.spans) {
    context.fillRect(x(span.start_step), 54, Math.max(1, x(span.end_step) - x(span.start_step)),
      12);
  }
  const legend = $('legend');
  legend.replaceChildren();
  for (const [source, colour] of Object.entries(SOURCE_COLOURS)) {
    const item = document.createElement('span');
    item.innerHTML = `<i style="background:${colour}"></i>`;
    item.append(source);
    legend.appendChild(item);
  }
}

function showReview(review) {
  state.review = review;
  const free = review.tags.filter((tag) => tag !== 'exclude');
  $('review-tags').value = free.join(', ');
  $('review-exclude').checked = review.excluded;
  $('review-reason').value = review.failure_reason || '';
  $('review-note').value = review.note || '';
  $('episode-flags').textContent = review.quality_flags.length
    ? review.quality_flags.map((f) => `${f.flag} (${f.steps} steps from ${f.first_step})`)
      .join('; ')
    : (review.quality_stats ? 'none' : 'not computed yet');
}

async function openEpisode(id) {
  const [detail, events, review] = await Promise.all([
    getJson(`/api/v1/episodes/${id}`),
    getJson(`/api/v1/episodes/${id}/events?limit=1000`),
    getJson(`/api/v1/episodes/${id}/review`),
  ]);
  $('episode').hidden = false;
  $('episode-id').textContent = id;
  $('episode-summary').textContent = `${detail.task} / ${detail.robot} / ${detail.mode}: `
    + `${detail.status}, ${detail.steps} steps; steps by source `
    + Object.entries(detail.steps_by_source).map(([s, n]) => `${s} ${n}`).join(', ');
  const list = $('episode-events');
  list.replaceChildren();
  for (const event of events.items) {
    const item = document.createElement('li');
    item.textContent = `step ${event.step ?? '-'}: ${event.kind} ${JSON.stringify(event.payload)}`;
    list.appendChild(item);
  }
  for (const row of document.querySelectorAll('tr.episode')) {
    row.classList.toggle('selected', row.dataset.episode === id);
  }
  showReview(review);
  drawTimeline(detail, events.items, review);
  state.episode = id;
  state.detail = detail;
  state.events = events.items;
}

async function saveReview(event) {
  event.preventDefault();
  const tags = $('review-tags').value.split(',').map((t) => t.trim()).filter(Boolean);
  if ($('review-exclude').checked) tags.push('exclude');
  try {
    const review = await getJson(`/api/v1/episodes/${state.episode}/review`, {
      method: 'PUT',
      headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ tags, note: $('review-note').value || null,
        failure_reason: $('review-reason').value || null }),
    });
    showReview(review);
    state.saved += 1;
    $('review-status').textContent = 'saved';
  } catch (error) {
    $('review-status').textContent = error.message;
  }
}

async function markSpan(event) {
  event.preventDefault();
  try {
    await getJson(`/api/v1/episodes/${state.episode}/spans`, {
      method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ start_step: Number($('span-start').value),
        end_step: Number($('span-end').value), label: $('span-label').value.trim() }),
    });
    const review = await getJson(`/api/v1/episodes/${state.episode}/review`);
    showReview(review);
    drawTimeline(state.detail, state.events, review);
    $('review-status').textContent = 'span marked';
  } catch (error) {
    $('review-status').textContent = error.message;
  }
}

async function download(event) {
  event.preventDefault();
  const response = await apiFetch(`/api/v1/episodes/${state.episode}/recording`);
  if (!response.ok) {
    $('review-status').textContent = `download: ${response.status}`;
    return;
  }
  const link = document.createElement('a');
  link.href = URL.createObjectURL(await response.blob());
  link.download = `${state.episode}.mcap`;
  link.click();
  URL.revokeObjectURL(link.href);
}

// ----------------------------------------------------------------------------- trends

function barChart(svg, groups) {
  const ns = 'http://www.w3.org/2000/svg';
  svg.replaceChildren();
  const width = Number(svg.getAttribute('width'));
  const height = Number(svg.getAttribute('height')) - 30;
  // At most 200 px a group: one group's two bars must still read as bars.
  const slot = Math.min(200, groups.length ? width / groups.length : width);
  groups.forEach((group, index) => {
    const values = [['success_rate', '#2ec27e'], ['human_share', '#3fa7ff']];
    values.forEach(([name, colour], k) => {
      const value = group[name] ?? 0;
      const bar = document.createElementNS(ns, 'rect');
      bar.setAttribute('x', String(index * slot + 6 + k * (slot - 12) / 2));
      bar.setAttribute('width', String(Math.max(1, (slot - 12) / 2 - 2)));
      bar.setAttribute('y', String(10 + height * (1 - value)));
      bar.setAttribute('height', String(height * value));
      bar.setAttribute('fill', colour);
      const title = document.createElementNS(ns, 'title');
      title.textContent = `${group.key ?? 'none'}: ${name} ${fixed(value)}`;
      bar.appendChild(title);
      svg.appendChild(bar);
    });
    const label = document.createElementNS(ns, 'text');
    label.setAttribute('x', String(index * slot + 6));
    label.setAttribute('y', String(height + 25));
    label.setAttribute('fill', '#9fb0c3');
    label.setAttribute('font-size', '11');
    label.textContent = `${group.key ?? 'none'} (${group.episodes})`;
    svg.appendChild(label);
  });
}

async function loadTrends() {
  const [versions, days] = await Promise.all([
    getJson('/api/v1/stats?group_by=policy_version'),
    getJson('/api/v1/stats?group_by=day'),
  ]);
  barChart($('chart-version'), versions.groups);
  barChart($('chart-day'), days.groups);
}

// ----------------------------------------------------------------------------- start

async function start() {
  const fragment = new URLSearchParams(location.hash.slice(1));
  if (fragment.get('key')) setApiKey(fragment.get('key'));
  const wanted = fragment.get('episode');
  if (location.hash) history.replaceState(null, '', '/web/dashboard');
  $('api-key').value = '';
  if (!apiKey()) {
    $('who').textContent = 'enter a key';
    return;
  }
  const me = await getJson('/api/v1/me');
  $('who').textContent = `${me.name} (${me.role})`;
  await Promise.all([loadEpisodes(), loadTrends(), refreshLive()]);
  if (wanted) await openEpisode(wanted);
  state.ready = true;
}

function fail(error) {
  state.error = String(error && error.message ? error.message : error);
  $('who').textContent = state.error;
}

$('key-form').addEventListener('submit', (event) => {
  event.preventDefault();
  setApiKey($('api-key').value.trim());
  $('api-key').value = '';
  start().catch(fail);
});
$('filters').addEventListener('submit', (event) => {
  event.preventDefault();
  loadEpisodes().catch(fail);
});
$('more').addEventListener('click', () => loadEpisodes(true).catch(fail));
$('review-form').addEventListener('submit', saveReview);
$('span-form').addEventListener('submit', markSpan);
$('download').addEventListener('click', download);
setInterval(refreshLive, 1000);
start().catch(fail);
