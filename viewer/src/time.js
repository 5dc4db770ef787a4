// Times at the interface are ISO 8601 with an offset (docs/viewer.md). The offset shown is the
// browser's own for that instant (so daylight saving is right where the browser's time zone is
// the city's), or a fixed one given in the URL (?tz=+02:00).

export function parseOffset(text) {
  const m = /^([+-])(\d\d):?(\d\d)$/.exec(text || '');
  if (!m) return null;
  return (m[1] === '-' ? -1 : 1) * (Number(m[2]) * 60 + Number(m[3]));
}

// Minutes east of UTC for instant `ms` (POSIX milliseconds).
export function offsetMinutes(ms, fixed) {
  return fixed ?? -new Date(ms).getTimezoneOffset();
}

const pad = (n, w = 2) => String(Math.trunc(n)).padStart(w, '0');

export function formatOffset(minutes) {
  const a = Math.abs(minutes);
  return `${minutes < 0 ? '-' : '+'}${pad(a / 60)}:${pad(a % 60)}`;
}

// "2026-06-21T16:00:00+02:00" for POSIX milliseconds `ms`.
export function isoWithOffset(ms, fixed) {
  const off = offsetMinutes(ms, fixed);
  const d = new Date(ms + off * 60000);
  return `${pad(d.getUTCFullYear(), 4)}-${pad(d.getUTCMonth() + 1)}-${pad(d.getUTCDate())}` +
    `T${pad(d.getUTCHours())}:${pad(d.getUTCMinutes())}:${pad(d.getUTCSeconds())}${formatOffset(off)}`;
}

// The local calendar day "YYYY-MM-DD" of `ms`.
export function localDay(ms, fixed) {
  return isoWithOffset(ms, fixed).slice(0, 10);
}

// An ISO 8601 time with an offset (or Z) to POSIX ms; NaN when it has none: the protocol needs one.
export function parseIso(text) {
  if (!/([+-]\d\d:?\d\d|Z)$/.test(text || '')) return NaN;
  return Date.parse(text);
}
