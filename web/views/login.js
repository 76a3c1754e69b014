// Login form.
import * as api from '../api.js';
import { showMsg } from '../format.js';

const $ = (id) => document.getElementById(id);

/** @param {{onLoggedIn: (user) => void}} ctx */
export function initLogin(ctx) {
  const form = $('login-form');
  const submit = $('login-submit');
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    const username = $('login-username').value.trim();
    const password = $('login-password').value;
    showMsg($('login-notice'), '');
    if (!username || !password) {
      showMsg($('login-error'), 'Enter your username and password.');
      return;
    }
    submit.disabled = true;
    showMsg($('login-error'), '');
    try {
      const res = await api.login(username, password);
      const user = res && res.user ? res.user : res;
      $('login-password').value = '';
      ctx.onLoggedIn(user);
    } catch (e) {
      showMsg($('login-error'), e.status === 401 ? 'Wrong username or password' : e.message);
      $('login-password').select();
    } finally {
      submit.disabled = false;
    }
  });
}

/** Show the login screen, optionally with a notice (e.g. "session expired"). */
export function resetLogin(notice) {
  showMsg($('login-error'), '');
  showMsg($('login-notice'), notice || '');
  $('login-password').value = '';
  setTimeout(() => ($('login-username').value ? $('login-password') : $('login-username')).focus(), 0);
}
