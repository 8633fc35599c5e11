// The viewer page: the job's native model (result/mesh.ply, materials.json, flash.json and the
// cameras), rendered by the relightable viewer (src/viewer).
import { fetchArtifact } from '../api';
import { h } from '../dom';
import { mountViewer } from '../viewer/controls';

export function showViewer(main: HTMLElement, jobId: string): () => void {
  const status = h('p', { class: 'hint', 'data-testid': 'viewer-status' }, 'Loading the model...');
  const container = h('div', { class: 'viewer', 'data-testid': 'viewer' });
  main.append(h('h1', {}, `Job ${jobId}: the reconstructed object`),
    h('p', {}, h('a', { href: `#/job/${jobId}` }, 'Back to the job'), ' · ',
      h('a', { href: `glb_preview.html#${jobId}` }, 'glTF preview')),
    status, container);
  let dispose: (() => void) | null = null;
  let left = false;
  (async () => {
    const text = async (name: string) => (await fetchArtifact(jobId, name)).text();
    const optional = (name: string) => text(name).catch(() => undefined);
    const [mesh, materials, flash, images] = await Promise.all([
      fetchArtifact(jobId, 'result/mesh.ply').then((r) => r.arrayBuffer()),
      text('result/materials.json'),
      optional('result/flash.json'),
      optional('result/sparse/images.txt'),
    ]);
    if (left) return;
    const viewer = mountViewer(container, { mesh, materials, flash, images });
    dispose = () => viewer.dispose();
    (window as any).__viewer = viewer;  // for the browser tests and the console
    status.textContent = 'Drag to orbit; pick a light and a view below.';
  })().catch((error) => (status.textContent = `Cannot show the model: ${error.message ?? error}`));
  return () => {
    left = true;
    dispose?.();
  };
}
