// Records what the page sends (hand, controller, intent messages) in the bridges' recording
// format (clients/vr_bridge/recording.py: JSON Lines, a header then one protocol message per
// line), so a WebXR session can be replayed later with `tandem-vr-bridge replay FILE`.
const RECORDED = new Set(['hand', 'controller', 'intent']);

export class PageRecorder {
  constructor() {
    this.active = false;
    this.lines = [];
    this.header = null;
  }

  start(device) {
    this.active = true;
    this.lines = [];
    this.header = { format: 'tandem-hand-recording', version: 1, frame: device?.frame || 'y_up',
                    device: { kind: device?.kind || 'vr_hand', model: device?.model || '',
                              handedness: 'right', rate_hz: 60 },
                    created: new Date().toISOString(), source: 'web' };
  }

  stop() {
    this.active = false;
  }

  add(message) {
    if (this.active && message && RECORDED.has(message.type)) this.lines.push(JSON.stringify(message));
  }

  toJSONL() {
    return [JSON.stringify(this.header), ...this.lines].join('\n') + '\n';
  }

  download(filename = 'tandem-recording.jsonl') {
    const url = URL.createObjectURL(new Blob([this.toJSONL()], { type: 'application/x-ndjson' }));
    const link = document.createElement('a');
    link.href = url;
    link.download = filename;
    link.click();
    setTimeout(() => URL.revokeObjectURL(url), 1000);
  }
}
