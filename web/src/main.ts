// The web front-end's entry: a hash router over the pages (sign in, my jobs, a new capture, a
// job, the viewer). The token stays in this browser (localStorage) until "Sign out".
import { savedToken, saveToken } from './api';
import { h, clear } from './dom';
import { showSignIn } from './pages/sign_in';
import { showJobs } from './pages/jobs';
import { showNewJob } from './pages/new_job';
import { showJob } from './pages/job';
import { showViewer } from './pages/view';

// A page draws into `main` and returns what to do when it is left (close streams, free GL).
export type Page = (main: HTMLElement, ...args: string[]) => (() => void) | void;

let leave: (() => void) | void;

function route(): void {
  const main = document.getElementById('main')!;
  const nav = document.getElementById('nav')!;
  if (leave) leave();
  leave = undefined;
  const [name, ...args] = location.hash.replace(/^#\/?/, '').split('/');
  const signedIn = !!savedToken();
  clear(
    nav,
    signedIn && h('a', { href: '#/jobs' }, 'My jobs'),
    signedIn && h('a', { href: '#/new', 'data-testid': 'nav-new' }, 'New capture'),
    signedIn &&
      h('a', { href: '#/signin', onclick: () => saveToken(null), 'data-testid': 'sign-out' }, 'Sign out'),
  );
  if (!signedIn && name !== 'signin') {
    location.hash = '#/signin';
    return;
  }
  const pages: Record<string, Page> = {
    signin: showSignIn,
    jobs: showJobs,
    new: showNewJob,
    job: showJob,
    view: showViewer,
  };
  const page = pages[name] ?? showJobs;
  clear(main);
  leave = page(main, ...args.map(decodeURIComponent));
}

window.addEventListener('hashchange', route);
route();
