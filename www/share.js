// @ts-check
// Share links: the scenario of the address's link (refused over the size limit, else decoded in a worker so a
// long link never holds the page), the banner that says why a link could not be opened, and Copy link.

import { share_link_max_bytes } from './pkg/quadftc_web.js';
import { $, byId } from './dom.js';

/** @typedef {import('./protocol.js').Scenario} Scenario */
/** @typedef {import('./runs.js').LinkAnswer} LinkAnswer */

/** The address without its fragment: what a share link is built on. */
export function baseUrl() {
  return location.href.split('#')[0];
}

/**
 * The scenario of the address's share link; null when there is none or it is refused, which the banner then
 * says (the page flies `fallback` instead). A link longer than quadftc-sim's limit is refused before it is
 * sent to the worker; nothing of the page is built from a refused link.
 *
 * @param {(link: string) => Promise<LinkAnswer>} decode the worker's decoder
 * @param {string} fallback the preset flown instead of a refused link
 * @returns {Promise<Scenario | null>}
 */
export async function scenarioFromLocation(decode, fallback) {
  const banner = $('link-banner');
  if (location.hash === '' || location.hash === '#') return null;
  const link = location.href;
  const limit = share_link_max_bytes();
  const answer = link.length > limit
    ? { error: `share link: it is ${link.length} bytes long, and a link may be at most ${limit} bytes` }
    : await decode(link);
  if ('scenario' in answer) {
    banner.hidden = true;
    return answer.scenario;
  }
  banner.textContent = `This link could not be opened: ${answer.error}. The default scenario (${fallback}) is loaded instead.`;
  banner.hidden = false;
  return null;
}

/** Copies the share link to the clipboard, or selects it where the clipboard is refused. */
export async function copyLink() {
  const field = byId('share-link', HTMLInputElement);
  const button = $('copy-link');
  try {
    await navigator.clipboard.writeText(field.value);
    button.textContent = 'Copied';
  } catch {
    field.select();
    button.textContent = 'Select and copy';
  }
  setTimeout(() => {
    button.textContent = 'Copy link';
  }, 1500);
}
