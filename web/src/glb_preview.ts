// The exported glTF (result/model.glb) in Google's <model-viewer>, the way other tools will show
// it: a check that the export stands upright and looks like the native model.
import '@google/model-viewer';
import { fetchArtifact, savedToken } from './api';

async function main(): Promise<void> {
  const jobId = location.hash.replace(/^#/, '');
  const status = document.getElementById('status')!;
  if (!savedToken()) {
    status.textContent = 'Sign in first (index.html).';
    return;
  }
  const blob = await (await fetchArtifact(jobId, 'result/model.glb')).blob();
  const viewer = document.getElementById('model') as HTMLElement & { src: string };
  viewer.addEventListener('load', () => {
    status.textContent = `job ${jobId}: result/model.glb`;
    document.body.dataset.loaded = 'true';
  });
  viewer.addEventListener('error', (e) => (status.textContent = `cannot show the glb: ${String((e as unknown as CustomEvent).detail)}`));
  viewer.src = URL.createObjectURL(blob);
}

main().catch((error) => (document.getElementById('status')!.textContent = String(error)));
