// Sign in with an API token (svbrdf-server writes the admin's to DATA_DIR/admin.token; an admin
// makes more with `svbrdf token create`). The token is checked against the server before it is
// kept, so a wrong one is said at once.
import { ApiError, call, saveToken } from '../api';
import { h } from '../dom';

export function showSignIn(main: HTMLElement): void {
  const input = h('input', {
    type: 'password',
    id: 'token',
    placeholder: 'svb_...',
    autocomplete: 'off',
    'data-testid': 'token-input',
  });
  const message = h('p', { class: 'error', 'data-testid': 'sign-in-error', role: 'alert' });
  const submit = async (event: Event) => {
    event.preventDefault();
    message.textContent = '';
    const token = input.value.trim();
    if (!token) {
      message.textContent = 'Paste your API token first.';
      return;
    }
    saveToken(token);
    try {
      await call('GET', '/v1/jobs?pageSize=1');
      location.hash = '#/jobs';
    } catch (error) {
      saveToken(null);
      message.textContent =
        error instanceof ApiError && error.status === 401
          ? 'This token is not valid on this server: check it (no spaces, the whole svb_... ' +
            'string) or ask an admin for a new one.'
          : `Cannot reach the server: ${error}`;
    }
  };
  main.append(
    h(
      'form',
      { class: 'card sign-in', onsubmit: submit },
      h('h1', {}, 'Sign in'),
      h('label', { for: 'token' }, 'API token'),
      input,
      h('button', { type: 'submit', 'data-testid': 'sign-in' }, 'Sign in'),
      message,
      h(
        'p',
        { class: 'hint' },
        'The server writes the first admin token to DATA_DIR/admin.token; ' +
          '`svbrdf token create NAME` makes one for another user.',
      ),
    ),
  );
  input.focus();
}
