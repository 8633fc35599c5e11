// mountViewer: the viewer's canvas plus a compact control bar over its bottom edge. Every
// control carries a data-testid (light-point, light-flash, light-env, env-<name>,
// env-rotation, view-full, view-albedo, view-normals, view-specular, view-weights,
// view-basis-<b>, exposure, shadows, drag-light, reset-view, panel-toggle) so that browser tests
// can drive it.

import { kEnvironments } from './environments';
import { loadNativeModel, type NativeModelFiles } from './native_model';
import { Viewer, type LightMode, type ViewName } from './viewer';

const kStyleId = 'svv-style';
const kCss = `
.svv-root { position: relative; width: 100%; height: 100%; overflow: hidden; background: #222;
  aspect-ratio: 4 / 3; min-height: 240px; }
.svv-canvas { position: absolute; inset: 0; }
.svv-panel { position: absolute; left: 0; right: 0; bottom: 0; display: flex; flex-wrap: wrap;
  align-items: center; gap: 3px 10px; padding: 4px 6px; font: 11px/1.2 system-ui, sans-serif;
  color: #ddd; background: rgba(18, 20, 24, 0.78); user-select: none; }
.svv-panel[data-collapsed="true"] > :not(.svv-toggle) { display: none; }
.svv-panel[data-collapsed="true"] { left: auto; background: none; }
.svv-group { display: flex; flex-wrap: wrap; align-items: center; gap: 2px; }
.svv-title { color: #99a; margin-right: 2px; }
.svv-panel button { font: inherit; color: #ddd; background: #343840; border: 1px solid #4a4f58;
  border-radius: 3px; padding: 1px 5px; cursor: pointer; }
.svv-panel button[aria-pressed="true"] { background: #4d7bd6; border-color: #6a95ea; color: #fff; }
.svv-panel label { display: flex; align-items: center; gap: 3px; }
.svv-panel input[type=range] { width: 80px; }
.svv-toggle { margin-left: auto; }
`;

function injectStyle() {
  if (document.getElementById(kStyleId)) return;
  const style = document.createElement('style');
  style.id = kStyleId;
  style.textContent = kCss;
  document.head.appendChild(style);
}

type Tag = keyof HTMLElementTagNameMap;

function element<K extends Tag>(
  tag: K,
  props: Partial<HTMLElementTagNameMap[K]> = {},
  testId?: string,
): HTMLElementTagNameMap[K] {
  const el: HTMLElementTagNameMap[K] = Object.assign(document.createElement(tag), props);
  if (testId) el.setAttribute('data-testid', testId);
  return el;
}

// A row of buttons of which one is pressed at a time.
interface ButtonItem {
  label: string;
  testId: string;
  onClick: () => void;
}

function buttonGroup(parent: HTMLElement, title: string, items: ButtonItem[], pressed: number) {
  const row = element('div', { className: 'svv-group' });
  row.appendChild(element('span', { className: 'svv-title', textContent: title }));
  const buttons = items.map((item, i) => {
    const b = element('button', { type: 'button', textContent: item.label }, item.testId);
    b.setAttribute('aria-pressed', String(i === pressed));
    b.addEventListener('click', () => {
      item.onClick();
      press(i);
    });
    row.appendChild(b);
    return b;
  });
  const press = (i: number) => buttons.forEach((b, k) => b.setAttribute('aria-pressed', String(k === i)));
  parent.appendChild(row);
  return { press };
}

// The index of `value` in `list`, for pressing the matching button.
function indexIn<T>(list: T[], value: T): number {
  return list.indexOf(value);
}

interface Range {
  min: number;
  max: number;
  step: number;
  value: number;
}

function slider(
  parent: HTMLElement,
  label: string,
  testId: string,
  range: Range,
  format: (v: number) => string,
  onInput: (v: number) => void,
) {
  const row = element('label', { className: 'svv-group', textContent: label });
  const [min, max, step, value] = [range.min, range.max, range.step, range.value].map(String);
  const input = element('input', { type: 'range', min, max, step, value }, testId);
  const out = element('span', { textContent: format(range.value) });
  input.addEventListener('input', () => {
    onInput(Number(input.value));
    out.textContent = format(Number(input.value));
  });
  row.append(input, out);
  parent.appendChild(row);
  return {
    set: (v: number) => {
      input.value = String(v);
      out.textContent = format(Number(input.value));
    },
  };
}

function checkbox(
  parent: HTMLElement,
  label: string,
  testId: string,
  checked: boolean,
  onChange: (on: boolean) => void,
) {
  const row = element('label', { title: label });
  const input = element('input', { type: 'checkbox', checked }, testId);
  input.addEventListener('change', () => onChange(input.checked));
  row.append(input, document.createTextNode(label));
  parent.appendChild(row);
  return { set: (on: boolean) => (input.checked = on) };
}

function buildPanel(viewer: Viewer): HTMLElement {
  const panel = element('div', { className: 'svv-panel' });
  const modes: { mode: LightMode; label: string; testId: string }[] = [
    { mode: 'point', label: 'Point', testId: 'light-point' },
    { mode: 'flash', label: 'Flash', testId: 'light-flash' },
    { mode: 'environment', label: 'Env', testId: 'light-env' },
  ];
  const modeItems = modes.map((m) => ({ ...m, onClick: () => viewer.setLightMode(m.mode) }));
  const lightGroup = buttonGroup(panel, 'Light', modeItems, 0);
  const envGroup = buttonGroup(
    panel,
    'Sky',
    kEnvironments.map((env) => ({
      label: env.label,
      testId: `env-${env.name}`,
      onClick: () => {
        viewer.setEnvironment(env.name);
        viewer.setLightMode('environment'); // choosing a sky means lighting with it
      },
    })),
    0,
  );
  const turn = slider(panel, 'Turn', 'env-rotation', { min: 0, max: 360, step: 1, value: 0 }, (v) => `${v}°`,
    (v) => viewer.setEnvironmentRotation(v));

  const names = viewer.model.materials.bases.map((b) => b.name);
  const fixed: { view: ViewName; label: string }[] = [
    { view: 'full', label: 'Full' },
    { view: 'albedo', label: 'Albedo' },
    { view: 'normals', label: 'Normals' },
    { view: 'specular', label: 'Specular' },
    { view: 'weights', label: 'Weights' },
  ];
  const views = [
    ...fixed.map((v) => ({ label: v.label, testId: `view-${v.view}`, view: v.view })),
    ...names.map((name, b) => ({ label: name, testId: `view-basis-${b}`, view: `basis${b}` as ViewName })),
  ];
  const viewItems = views.map((v) => ({ ...v, onClick: () => viewer.setView(v.view) }));
  const viewGroup = buttonGroup(panel, 'View', viewItems, 0);

  const signed = (v: number) => `${v >= 0 ? '+' : ''}${v.toFixed(1)}`;
  const exposure = slider(panel, 'EV', 'exposure', { min: -6, max: 6, step: 0.1, value: 0 }, signed,
    (v) => viewer.setExposure(v));
  const shadows = checkbox(panel, 'Shadows', 'shadows', true, (on) => viewer.setShadows(on));
  const dragLight = checkbox(panel, 'Drag light', 'drag-light', false, (on) => viewer.setDragMovesLight(on));
  panel.appendChild(element('span', { className: 'svv-title', textContent: 'Shift-drag: light' }));
  const reset = element('button', { type: 'button', textContent: 'Reset view' }, 'reset-view');
  reset.addEventListener('click', () => viewer.resetView());
  panel.appendChild(reset);
  const help = 'Drag: orbit. Shift-drag: move the light (or turn the environment). Wheel: zoom.';
  const toggle = element('button', { type: 'button', className: 'svv-toggle', textContent: 'Hide', title: help },
    'panel-toggle');
  toggle.addEventListener('click', () => {
    const collapsed = panel.dataset.collapsed !== 'true';
    panel.dataset.collapsed = String(collapsed);
    toggle.textContent = collapsed ? 'Controls' : 'Hide';
  });
  panel.appendChild(toggle);

  // Follow the viewer, whoever changed it (these controls, a drag, or the page's own calls).
  viewer.onChange((state) => {
    lightGroup.press(indexIn(modes.map((m) => m.mode), state.lightMode));
    envGroup.press(indexIn(kEnvironments.map((e) => e.name), state.environment));
    viewGroup.press(indexIn(views.map((v) => v.view), state.view));
    turn.set(Math.round(state.environmentRotationDeg));
    exposure.set(state.exposureEv);
    shadows.set(state.shadows);
    dragLight.set(state.dragMovesLight);
  });
  return panel;
}

// Parses the model's files (throwing an Error that names the bad file and field), fills
// `container` with the canvas and the panel, and returns the viewer; viewer.dispose() removes
// both. The canvas fills the container's height when it has one, and is 4:3 of its width
// when it has none.
export function mountViewer(container: HTMLElement, files: NativeModelFiles): Viewer {
  const model = loadNativeModel(files);
  injectStyle();
  const root = element('div', { className: 'svv-root' });
  const host = element('div', { className: 'svv-canvas' });
  root.appendChild(host);
  container.appendChild(root);
  let viewer: Viewer;
  try {
    viewer = new Viewer(host, model);
  } catch (e) {
    root.remove();
    throw e;
  }
  root.appendChild(buildPanel(viewer));
  viewer.onDispose(() => root.remove());
  return viewer;
}
