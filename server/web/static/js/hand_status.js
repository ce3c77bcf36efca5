// What the page says about a hand policy's hand (`state.hand`, copilot sessions): whose it is,
// its phase and grip force, and what the operator's release would do now, so the operator
// knows when letting go works (only while the policy is closing or holding).
const HINTS = Object.freeze({
  open: 'closes at the object',
  closing: 'release to open',
  holding: 'release to open',
  releasing: 'opening',
});

const OWNERS = Object.freeze({ 'policy:hand': 'policy' });

// `hand` is `state.hand` ({source, phase, grip_force}) or undefined/null (no hand policy).
export function handStatus(hand) {
  if (!hand) return null;
  const owner = OWNERS[hand.source] ?? hand.source;
  const force = `${Number(hand.grip_force).toFixed(1)} N`;
  const hint = HINTS[hand.phase] ?? '';
  return {
    owner, phase: hand.phase, force, hint,
    releasable: hand.phase === 'closing' || hand.phase === 'holding',
    text: `Hand: ${owner} — ${hand.phase} — ${force}${hint ? `; ${hint}` : ''}`,
    short: `hand ${hand.phase} ${force}`,
  };
}
