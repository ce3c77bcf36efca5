// Where the page keeps its credentials, so that none ever travels in a URL's query string
// (which the server's access log and the browser's history would keep):
// - the API key (REST: sessions, calibrations) is entered once and kept in localStorage;
// - a session's operator token comes in the URL fragment (`#token=...`, never sent to any
//   server) or the form, and is kept in sessionStorage for a reload of this tab;
// - the fragment is wiped from the address bar as soon as it is read.
const KEY_STORAGE = 'tandem.apiKey';
const TOKEN_STORAGE = 'tandem.token.';

export function apiKey() {
  return localStorage.getItem(KEY_STORAGE) || '';
}

export function setApiKey(key) {
  if (key) localStorage.setItem(KEY_STORAGE, key);
  else localStorage.removeItem(KEY_STORAGE);
}

// fetch() with the API key as `Authorization: Bearer`.
export function apiFetch(url, options = {}) {
  const headers = new Headers(options.headers || {});
  const key = apiKey();
  if (key) headers.set('Authorization', `Bearer ${key}`);
  return fetch(url, { ...options, headers });
}

export function rememberToken(sessionId, token) {
  sessionStorage.setItem(TOKEN_STORAGE + sessionId, token);
}

export function rememberedToken(sessionId) {
  return sessionStorage.getItem(TOKEN_STORAGE + sessionId) || '';
}

// The page's address without any credential: `/web/?session=ID&operator=NAME`.
export function cleanAddress(sessionId, operator) {
  const query = new URLSearchParams();
  if (sessionId) query.set('session', sessionId);
  if (operator) query.set('operator', operator);
  const text = query.toString();
  history.replaceState(null, '', text ? `/web/?${text}` : '/web/');
}

// What the address brings: session and operator from the query, token and key from the
// fragment. (A `?token=` of an old link is still taken, but it has reached the server by then:
// its access log redacts it.)
export function readAddress() {
  const query = new URLSearchParams(location.search);
  const fragment = new URLSearchParams(location.hash.slice(1));
  const session = fragment.get('session') || query.get('session') || '';
  const found = {
    session,
    operator: query.get('operator') || fragment.get('operator') || '',
    token: fragment.get('token') || query.get('token') || (session ? rememberedToken(session) : ''),
    key: fragment.get('key') || '',
  };
  if (found.key) setApiKey(found.key);
  if (found.session && found.token) rememberToken(found.session, found.token);
  if (location.hash || query.has('token')) cleanAddress(found.session, found.operator);
  return found;
}
